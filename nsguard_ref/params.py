"""Parameters: ``spec/params.toml`` loaded into a frozen, typed, range-checked object.

The TOML file is the single source of every number the rules use. It describes each parameter
once (``[parameter.NAME]``: unit, valid range, symbol, provenance) and gives the values of each
profile (``[profile.NAME]``, optionally inheriting another profile). :func:`load_params` resolves
a profile, applies an optional user override file, and checks every value against its range, so a
bad value or an unknown key fails with an error naming the parameter, the value and what is
allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from nsguard_ref._resources import spec_path
from nsguard_ref.errors import ParamError

PROFILES: tuple[str, ...] = ("paper", "sampled", "rss")
"""The profiles shipped in ``spec/params.toml``."""


@dataclass(frozen=True, slots=True)
class ParamInfo:
    """Metadata of one parameter, as declared in ``[parameter.NAME]``.

    Parameters
    ----------
    name
        The parameter's key (units in the name).
    kind
        ``"float"``, ``"int"``, ``"bool"`` or ``"choice"``.
    unit
        SI unit (``"1"`` for dimensionless); empty for bool and choice.
    low, high
        Closed valid range for numeric kinds.
    choices
        Allowed values for ``"choice"``.
    symbol
        LaTeX symbol used in the docs.
    description, provenance
        Meaning and the source of the default value.
    """

    name: str
    kind: str
    unit: str
    low: float | None
    high: float | None
    choices: tuple[str, ...]
    symbol: str
    description: str
    provenance: str


@dataclass(frozen=True, slots=True)
class Params:
    """All parameters of one resolved profile. Units are in the names; decelerations positive.

    See ``spec/params.toml`` (or ``docs/parameters.md``) for each value's range and provenance.
    """

    profile: str
    dt_s: float
    a_throttle_max_mps2: float
    a_brake_max_mps2: float
    a_ego_mps2: float
    a_obs_mps2: float
    delta_brake_s: float
    v_comfort_mps: float
    omega_nominal_m: float
    omega_tight_m: float
    y_bypass_m: float
    n_bypass: int
    c_min: float
    r_assoc_m: float
    front_overhang_m: float
    rear_overhang_m: float
    half_width_m: float
    margin_m: float
    d_emergency_m: float
    v_pull_away_mps: float
    n_confirm: int
    n_hold: int
    r1_velocity_hold: bool
    r1_throttle_block: Literal["paper", "stopping_distance"]
    r1_distance: Literal["paper", "rss"]
    rss_accel_max_mps2: float
    urban_ceiling_mps: float
    g_speed_min: float
    a_red_mps2: float
    tl_buffer_m: float
    p_cap_min: float
    yellow_is_red: bool
    dilemma_zone: bool
    a_ped_mps2: float
    omega_ped_m: float
    v_ped_max_mps: float
    ped_buffer_m: float
    ped_t_reach_max_s: float
    wheelbase_m: float
    steer_gain_rad: float
    a_lat_max_mps2: float
    s_floor: float
    sampled: bool
    provenance: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def replace(self, **changes: Any) -> Params:
        """Return a copy with ``changes`` applied, range-checked like a loaded profile."""
        values = {f: getattr(self, f) for f in parameter_names()}
        for key, value in changes.items():
            if key not in values:
                raise ParamError(f"unknown parameter {key!r}")
            values[key] = value
        return _build(self.profile, values, dict(self.provenance), "replace()")

    def as_dict(self) -> dict[str, Any]:
        """The parameter values as a plain dict (no provenance)."""
        return {f: getattr(self, f) for f in parameter_names()}


def parameter_names() -> tuple[str, ...]:
    """Names of the parameter fields of :class:`Params`, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(Params) if f.name not in ("profile", "provenance"))


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise ParamError(f"parameter file not found: {path}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{path}: not valid TOML: {exc}") from exc


@functools.cache
def _spec_document_cached() -> dict[str, Any]:
    return _read_toml(spec_path("params.toml"))


def spec_document() -> dict[str, Any]:
    """The parsed ``spec/params.toml`` shipped with the package (a fresh copy: callers may edit it)."""
    return copy.deepcopy(_spec_document_cached())


@functools.cache
def _parameter_info_cached() -> dict[str, ParamInfo]:
    return _parameter_info(_spec_document_cached())


def parameter_info() -> dict[str, ParamInfo]:
    """Metadata of every parameter declared in ``spec/params.toml``."""
    return dict(_parameter_info_cached())


def _parameter_info(doc: Mapping[str, Any]) -> dict[str, ParamInfo]:
    out: dict[str, ParamInfo] = {}
    for name, meta in doc["parameter"].items():
        kind = meta.get("type", "float")
        rng = meta.get("range")
        out[name] = ParamInfo(
            name=name,
            kind=kind,
            unit=meta.get("unit", ""),
            low=None if rng is None else float(rng[0]),
            high=None if rng is None else float(rng[1]),
            choices=tuple(meta.get("choices", ())),
            symbol=meta.get("symbol", ""),
            description=meta["description"],
            provenance=meta["provenance"],
        )
    return out


def _check_value(info: ParamInfo, value: object, source: str) -> float | int | bool | str:
    where = f"{source}: parameter {info.name!r}"
    if info.kind == "bool":
        if not isinstance(value, bool):
            raise ParamError(f"{where} = {value!r}: expected true or false")
        return value
    if info.kind == "choice":
        if value not in info.choices:
            raise ParamError(f"{where} = {value!r}: expected one of {list(info.choices)}")
        return str(value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamError(f"{where} = {value!r}: expected a number in {info.unit}")
    if info.kind == "int" and not (isinstance(value, int) or float(value).is_integer()):
        raise ParamError(f"{where} = {value!r}: expected a whole number")
    num = float(value)
    if info.low is None or info.high is None:
        raise ParamError(f"{where}: spec/params.toml declares no range for this number")
    if not math.isfinite(num) or not info.low <= num <= info.high:
        raise ParamError(
            f"{where} = {value!r} is outside its valid range [{info.low:g}, {info.high:g}] {info.unit}"
        )
    return int(num) if info.kind == "int" else num


def _build(profile: str, values: Mapping[str, Any], provenance: dict[str, str], source: str) -> Params:
    info = parameter_info()
    names = parameter_names()
    declared = set(info)
    if declared != set(names):  # spec and code must describe the same parameters
        raise ParamError(
            f"spec/params.toml and Params disagree: only in spec {sorted(declared - set(names))}, "
            f"only in code {sorted(set(names) - declared)}"
        )
    checked: dict[str, Any] = {}
    for name in names:
        if name not in values:
            raise ParamError(f"{source}: parameter {name!r} has no value in profile {profile!r}")
        checked[name] = _check_value(info[name], values[name], source)
    if checked["omega_tight_m"] > checked["omega_nominal_m"]:
        raise ParamError(
            f"{source}: parameter 'omega_tight_m' = {checked['omega_tight_m']!r} must not exceed "
            f"omega_nominal_m = {checked['omega_nominal_m']!r}"
        )
    return Params(profile=profile, provenance=provenance, **checked)


def _resolve_profile(doc: Mapping[str, Any], name: str, source: str) -> tuple[dict[str, Any], dict[str, str]]:
    profiles = doc.get("profile", {})
    if name not in profiles:
        raise ParamError(f"{source}: unknown profile {name!r}; known profiles: {sorted(profiles)}")
    chain: list[str] = []
    cur: str | None = name
    while cur is not None:
        if cur in chain:
            raise ParamError(f"{source}: profile inheritance cycle {[*chain, cur]}")
        if cur not in profiles:
            raise ParamError(f"{source}: profile {chain[-1]!r} inherits unknown profile {cur!r}")
        chain.append(cur)
        cur = profiles[cur].get("inherit")
    values: dict[str, Any] = {}
    provenance: dict[str, str] = {}
    for prof in reversed(chain):
        table = dict(profiles[prof])
        table.pop("inherit", None)
        table.pop("description", None)
        provenance.update(table.pop("provenance", {}))
        values.update(table)
    return values, provenance


def _check_keys(keys: Mapping[str, Any], source: str, context: str) -> None:
    known = set(parameter_names())
    for key in keys:
        if key not in known:
            raise ParamError(f"{source}: unknown parameter {key!r} in {context}")


def load_params(profile: str = "paper", override: str | Path | Mapping[str, Any] | None = None) -> Params:
    """Load one profile from ``spec/params.toml``, optionally overridden.

    Parameters
    ----------
    profile
        ``"paper"`` (the paper's equations as printed), ``"sampled"`` (sampled-data safe bounds)
        or ``"rss"`` (full RSS distance in R1), or a profile defined in ``override``.
    override
        A user TOML file (or an already-parsed mapping). Top-level keys override parameter values
        of the selected profile; a ``[profile.NAME]`` table may define new profiles (which may
        ``inherit`` a shipped one) or override shipped ones.

    Returns
    -------
    Params
        The frozen, range-checked parameter set.

    Raises
    ------
    ParamError
        Unknown profile or key, wrong type, or a value outside its valid range; the message names
        the parameter, the value and the allowed range.
    """
    doc = spec_document()
    source = "spec/params.toml"
    user: dict[str, Any] = {}
    if override is not None:
        if isinstance(override, Mapping):
            user, source = dict(override), "override"
        else:
            user, source = _read_toml(Path(override)), str(override)
        user_profiles = user.pop("profile", {})
        if not isinstance(user_profiles, Mapping):
            raise ParamError(f"{source}: 'profile' must be a table of profiles")
        for pname, table in user_profiles.items():
            _check_keys(
                {k: v for k, v in table.items() if k not in ("inherit", "description", "provenance")},
                source,
                f"[profile.{pname}]",
            )
            merged = dict(doc["profile"].get(pname, {}))
            merged.update(table)
            doc["profile"][pname] = merged
        _check_keys(user, source, "the top level")
    values, provenance = _resolve_profile(doc, profile, source)
    _check_keys(values, source, f"profile {profile!r}")
    for key in user:
        provenance[key] = f"user override ({source})"
    values.update(user)
    return _build(profile, values, provenance, source)
