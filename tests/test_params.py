"""Parameter loading: every profile loads, bad values name the parameter, overrides apply."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from nsguard_ref.errors import ParamError
from nsguard_ref.params import PROFILES, Params, load_params, parameter_info, parameter_names


@pytest.mark.parametrize("profile", PROFILES)
def test_every_shipped_profile_loads_and_is_frozen(profile: str) -> None:
    p = load_params(profile)
    assert p.profile == profile
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.dt_s = 1.0  # type: ignore[misc]


def test_spec_and_dataclass_declare_the_same_parameters() -> None:
    assert set(parameter_info()) == set(parameter_names())


def test_every_numeric_parameter_has_unit_range_and_provenance() -> None:
    for info in parameter_info().values():
        assert info.provenance
        if info.kind in ("float", "int"):
            assert info.unit, info.name
            assert info.low is not None and info.high is not None and info.low <= info.high


def test_profiles_differ_where_the_design_says() -> None:
    paper, sampled, rss = (load_params(p) for p in PROFILES)
    assert not paper.sampled and sampled.sampled
    assert paper.r1_distance == "paper" and rss.r1_distance == "rss"
    assert rss.provenance["delta_brake_s"].startswith("rss")


def test_out_of_range_value_names_parameter_value_and_range() -> None:
    with pytest.raises(ParamError, match=r"'dt_s' = 5\.0 is outside its valid range \[0\.001, 1\] s"):
        load_params("paper", {"dt_s": 5.0})


@pytest.mark.parametrize(
    ("override", "pattern"),
    [
        ({"no_such_thing": 1.0}, "unknown parameter 'no_such_thing'"),
        ({"a_ego_mps2": "fast"}, "'a_ego_mps2' = 'fast': expected a number"),
        ({"a_ego_mps2": True}, "'a_ego_mps2' = True: expected a number"),
        ({"n_hold": 2.5}, "'n_hold' = 2.5: expected a whole number"),
        ({"sampled": 1}, "'sampled' = 1: expected true or false"),
        ({"r1_distance": "fancy"}, "'r1_distance' = 'fancy': expected one of"),
        ({"a_obs_mps2": float("nan")}, "'a_obs_mps2' = nan is outside"),
        ({"omega_tight_m": 5.0}, "must not exceed omega_nominal_m"),
    ],
)
def test_bad_overrides_are_errors_naming_the_parameter(override: dict[str, object], pattern: str) -> None:
    with pytest.raises(ParamError, match=pattern):
        load_params("paper", override)


def test_unknown_profile_is_an_error_listing_the_known_ones() -> None:
    with pytest.raises(ParamError, match=r"unknown profile 'fast'.*'paper'"):
        load_params("fast")


def test_user_toml_overrides_values_and_defines_profiles(tmp_path: Path) -> None:
    f = tmp_path / "mine.toml"
    f.write_text('v_comfort_mps = 3.0\n[profile.wet]\ninherit = "sampled"\na_brake_max_mps2 = 5.0\n')
    p = load_params("paper", f)
    assert p.v_comfort_mps == 3.0 and p.provenance["v_comfort_mps"].startswith("user override")
    wet = load_params("wet", f)
    assert wet.sampled and wet.a_brake_max_mps2 == 5.0 and wet.v_comfort_mps == 3.0


def test_user_toml_with_a_bad_key_in_a_profile_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text("[profile.paper]\nspeeed = 1\n")
    with pytest.raises(ParamError, match=r"bad\.toml: unknown parameter 'speeed' in \[profile\.paper\]"):
        load_params("paper", f)


def test_replace_is_range_checked() -> None:
    p = load_params()
    assert p.replace(dt_s=0.1).dt_s == 0.1
    with pytest.raises(ParamError, match="'dt_s'"):
        p.replace(dt_s=-1.0)
    assert isinstance(p, Params)
