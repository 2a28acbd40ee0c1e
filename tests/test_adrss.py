"""R1's safe distance against Intel's ad-rss-lib (DESIGN §9): an independently written implementation.

ad-rss is an optional dependency (PyPI ``ad-rss``); CI installs it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("ad_rss")

from nsguard_ref.external import ExternalError
from nsguard_ref.external.adrss import AdRss, R1AdRss, reduction
from nsguard_ref.formulas import Formulas
from nsguard_ref.params import Params, load_params

SPEED_PRECISION_MPS = 1e-3
"""ad-rss's physics types compare with a precision of 1e-3: a follower slower than this is taken
as standing (distance 0). Situations below it are tested separately."""

ACCEL_PRECISION_MPS2 = 1e-4
"""ad-rss's acceleration precision: below it (but above 0) its response-time distance uses the end
speed for the whole response time, (v + aρ)·ρ instead of vρ + aρ²/2 — an excess of aρ²/2 < 4.5e-4 m
(found by hypothesis; tested separately)."""

REL_TOL = 1e-12

MAX_SPEED_MPS = 30.0
"""Speeds are drawn in [-30, 30] m/s: the closing speed plus the response-time acceleration (at most
60 + 3·10 = 90 m/s) then stays inside ad-rss's speed range (<= 100 m/s), where its
max_speed_on_acceleration limit does not bind."""

_LIB = AdRss()


@pytest.fixture(scope="module")
def lib() -> AdRss:
    return _LIB


def _random_params(rng: np.random.Generator, profile: str) -> Params:
    """A profile with its R1 parameters drawn across their valid ranges (response time > 0)."""
    return load_params(profile).replace(
        a_ego_mps2=float(rng.uniform(0.5, 12.0)),
        a_obs_mps2=float(rng.uniform(0.5, 12.0)),
        delta_brake_s=float(rng.uniform(0.01, 3.0)),
        rss_accel_max_mps2=float(rng.uniform(0.0, 10.0)),
    )


DISTANCE_PRECISION_M = 1e-3
"""ad-rss clips its distance at 0 with a fuzzy comparison: a negative distance within 1e-3 m is
returned unclipped (found by hypothesis: −2.4e-4 m at v_ego 0.001, v_obs 0.03125)."""


def _close(ours: float, theirs: float) -> bool:
    tol = REL_TOL * max(1.0, abs(theirs))
    unclipped_ok = -DISTANCE_PRECISION_M < ours < 0.0 and abs(ours - theirs) <= tol
    return abs(max(ours, 0.0) - theirs) <= tol or unclipped_ok


def test_known_answer_paper_defaults_both_cases(lib: AdRss) -> None:
    """By hand, paper profile (a_ego 4, a_obs 8, δ 0.3):

    - v_ego 10, v_obs 5: 10²/8 − 5²/16 + 10·0.3 = 12.5 − 1.5625 + 3 = 13.9375 m;
    - v_ego 10, v_obs −10 (closing 20): 20²/8 + 20·0.3 = 50 + 6 = 56 m;
    - v_ego 5, v_obs 20: Eq. 7 is 25/8 − 400/16 + 1.5 = −20.375 m, ad-rss clips to 0.
    """
    p = load_params("paper")
    ours, theirs = Formulas(p), R1AdRss(p, lib)
    assert ours.d_safe_m(10.0, 5.0) == theirs.d_safe_m(10.0, 5.0) == 13.9375
    assert ours.d_safe_m(10.0, -10.0) == theirs.d_safe_m(10.0, -10.0) == 56.0
    assert ours.d_safe_m(5.0, 20.0) == -20.375
    assert theirs.d_safe_m(5.0, 20.0) == 0.0


def test_known_answer_rss_profile(lib: AdRss) -> None:
    """By hand, rss profile (a_accel 3.5, ρ 1, a_ego 4, a_obs 8), v_ego 10, v_obs 5:
    10·1 + 3.5/2 + (10 + 3.5)²/8 − 25/16 = 10 + 1.75 + 22.78125 − 1.5625 = 32.96875 m."""
    p = load_params("rss")
    assert Formulas(p).d_safe_m(10.0, 5.0) == R1AdRss(p, lib).d_safe_m(10.0, 5.0) == 32.96875


@pytest.mark.parametrize("profile", ["paper", "rss"])
def test_d_safe_equals_ad_rss_on_10000_seeded_situations(lib: AdRss, profile: str) -> None:
    """10,000 situations per profile, parameters and speeds drawn (seeded) across their ranges.

    Known answer: the two hand-computed cases above (13.9375 m, 32.96875 m) are members of this
    property. ``paper``: Eq. 7 with ad-rss's same-direction distance at accel_max = 0; ``rss``: the full
    RSS distance (accel_max = rss_accel_max_mps2). Both cases of Eq. 7 (v_obs >= 0 and v_obs < 0).
    """
    rng = np.random.default_rng(20260707 if profile == "paper" else 20260708)
    worst = 0.0
    for _ in range(100):
        p = _random_params(rng, profile)
        ours, theirs = Formulas(p), R1AdRss(p, lib)
        for _ in range(100):
            v_ego = float(rng.uniform(SPEED_PRECISION_MPS, MAX_SPEED_MPS))
            v_obs = float(rng.uniform(-MAX_SPEED_MPS, MAX_SPEED_MPS))
            if rng.random() < 0.05:
                v_obs = 0.0  # the case boundary of Eq. 7
            d_ours, d_theirs = ours.d_safe_m(v_ego, v_obs), theirs.d_safe_m(v_ego, v_obs)
            assert _close(d_ours, d_theirs), (p, v_ego, v_obs, d_ours, d_theirs)
            worst = max(worst, abs(max(d_ours, 0.0) - d_theirs))
    print(f"\n{profile}: max |max(d_safe, 0) - ad-rss| over 10,000 situations = {worst:.3e} m")


@settings(max_examples=500, deadline=None)
@given(
    v_ego=st.floats(SPEED_PRECISION_MPS, MAX_SPEED_MPS, allow_subnormal=False),
    # ad-rss squares speeds in its own range-checked type: |v| below its precision underflows
    # there (1e-154² is refused), and it treats such speeds as standing anyway.
    v_obs=st.one_of(
        st.just(0.0),
        st.floats(SPEED_PRECISION_MPS, MAX_SPEED_MPS),
        st.floats(-MAX_SPEED_MPS, -SPEED_PRECISION_MPS),
    ),
    a_ego=st.floats(0.5, 12.0),
    a_obs=st.floats(0.5, 12.0),
    rho=st.floats(0.01, 3.0),
    a_accel=st.one_of(st.just(0.0), st.floats(ACCEL_PRECISION_MPS2, 10.0)),
    profile=st.sampled_from(["paper", "rss"]),
)
def test_d_safe_equals_ad_rss_property(
    v_ego: float, v_obs: float, a_ego: float, a_obs: float, rho: float, a_accel: float, profile: str
) -> None:
    """Hypothesis twin of the seeded batch (shrinks to a readable case on failure).

    Values where ad-rss's own precision takes over are excluded and tested below: subnormal inputs,
    accelerations below 1e-4 m/s² (its precision) and so small (2.2e-308) that an intermediate
    product leaves its physics type's range.

    Known answer: v_ego 10, v_obs −10 under ``paper`` gives 56 m from both (see the first test).
    """
    p = load_params(profile).replace(
        a_ego_mps2=a_ego, a_obs_mps2=a_obs, delta_brake_s=rho, rss_accel_max_mps2=a_accel
    )
    d_ours, d_theirs = Formulas(p).d_safe_m(v_ego, v_obs), R1AdRss(p, _LIB).d_safe_m(v_ego, v_obs)
    assert _close(d_ours, d_theirs)


def test_ad_rss_takes_followers_slower_than_its_precision_as_standing(lib: AdRss) -> None:
    """ad-rss's speed precision: at v_ego = 0.0005 m/s behind a standing obstacle Eq. 7 gives
    0.0005·0.3 + 0.0005²/8 = 1.5003125e-4 m, ad-rss 0 m; at 0.001 m/s both give 3.00125e-4 m."""
    p = load_params("paper")
    ours, theirs = Formulas(p), R1AdRss(p, lib)
    assert ours.d_safe_m(0.0005, 0.0) == pytest.approx(1.5003125e-4, rel=1e-12)
    assert theirs.d_safe_m(0.0005, 0.0) == 0.0
    assert ours.d_safe_m(0.001, 0.0) == pytest.approx(theirs.d_safe_m(0.001, 0.0), rel=1e-12)


def test_ad_rss_acceleration_below_its_precision_counts_the_end_speed() -> None:
    """rss profile with a_ego = a_obs = 1, ρ = 1, v_ego = 1, v_obs = 0, accel_max = 1e-5 (below ad-rss's
    1e-4 precision): RSS gives 1 + 1e-5/2 + (1 + 1e-5)²/2 = 1.50001500005 m; ad-rss adds aρ²/2 = 5e-6
    more (1.50002000005 m). At accel_max = 1e-4 both agree (1.500150005 m)."""
    for a_accel, excess in ((1e-5, 5e-6), (1e-4, 0.0)):
        p = load_params("rss").replace(rss_accel_max_mps2=a_accel, a_ego_mps2=1.0, a_obs_mps2=1.0)
        ours, theirs = Formulas(p).d_safe_m(1.0, 0.0), R1AdRss(p, _LIB).d_safe_m(1.0, 0.0)
        assert ours == pytest.approx(1.0 + a_accel / 2 + (1.0 + a_accel) ** 2 / 2, rel=1e-14)
        assert theirs - ours == pytest.approx(excess, abs=1e-14)


@pytest.mark.parametrize("profile", ["paper", "rss"])
def test_v_allow_equals_bisection_on_ad_rss(lib: AdRss, profile: str) -> None:
    """v_allow (the symbolic inversion of Eq. 7) against a bisection on ad-rss's distance, 1,000
    seeded (gap, v_obs) pairs per profile with the profile's own parameters.

    Known answer (paper, gap 30 m, v_obs 5): v²/8 + 0.3 v − 25/16 = 30, i.e. v² + 2.4 v − 252.5 = 0,
    v = (−2.4 + √1015.76)/2 = 14.73549… m/s. Where no speed is safe (an approaching obstacle within its
    own stopping distance, or under ``rss`` a gap below the acceleration-during-response distance)
    the bisection gives 0; the comparison is with max(v_allow, 0) (see the report for the ``rss``
    profile's negative v_allow). Tolerance: ad-rss's speed precision (1e-3 m/s).
    """
    p = load_params(profile)
    ours, theirs = Formulas(p), R1AdRss(p, lib)
    if profile == "paper":
        assert ours.v_allow_mps(30.0, 5.0) == pytest.approx((-2.4 + math.sqrt(1015.76)) / 2, rel=1e-12)
        assert theirs.v_allow_mps(30.0, 5.0) == pytest.approx(14.735494971917252, abs=1e-8)
    rng = np.random.default_rng(7 if profile == "paper" else 8)
    worst = 0.0
    for _ in range(1000):
        gap = float(rng.uniform(0.0, 150.0))
        v_obs = float(rng.uniform(-30.0, 30.0))
        va_ours = max(ours.v_allow_mps(gap, v_obs), 0.0)
        va_theirs = theirs.v_allow_mps(gap, v_obs)
        worst = max(worst, abs(va_ours - va_theirs))
        assert va_ours == pytest.approx(va_theirs, abs=SPEED_PRECISION_MPS), (gap, v_obs)
        if theirs.d_safe_m(0.0, v_obs) <= gap:  # some speed is safe: the bisection's is, under ad-rss
            assert theirs.d_safe_m(va_theirs, v_obs) <= gap
        else:
            assert va_theirs == va_ours == 0.0
    print(f"\n{profile}: max |v_allow - bisection(ad-rss)| over 1,000 pairs = {worst:.3e} m/s")


def test_opposite_direction_rss_never_exceeds_eq7_closing_case(lib: AdRss) -> None:
    """Eq. 7's closing-speed case credits no braking of the obstacle; RSS's opposite-direction
    distance lets it brake too, so RSS ≤ Eq. 7, with equality when the ego stands.

    Known answer (paper, v_ego 10, v_obs −10): Eq. 7 = 20²/8 + 20·0.3 = 56 m; RSS = 2·(10·0.3 +
    10²/8) = 31 m; difference 25 m. Measured over a 0.5 m/s grid on [0, 30]² (numbers in
    docs/adrss.md).
    """
    p = load_params("paper")
    ours, theirs = Formulas(p), R1AdRss(p, lib)
    assert ours.d_safe_m(10.0, -10.0) == 56.0
    assert theirs.opposite_direction_m(10.0, -10.0) == 31.0
    grid = np.arange(0.0, 30.0 + 1e-9, 0.5)
    diffs = []
    for v_ego in grid:
        for v_app in grid[1:]:
            d7 = ours.d_safe_m(float(v_ego), float(-v_app))
            rss = theirs.opposite_direction_m(float(v_ego), float(-v_app))
            assert rss <= d7 + 1e-9
            if v_ego == 0.0:
                assert rss == pytest.approx(d7, rel=1e-12)
            diffs.append(d7 - rss)
    arr = np.asarray(diffs)
    print(
        f"\nEq.7 closing case - RSS opposite direction over {arr.size} grid points: "
        f"max {arr.max():.2f} m, median {np.median(arr):.2f} m, mean {arr.mean():.2f} m"
    )


def test_ad_rss_float32_is_refused_with_a_project_error(lib: AdRss) -> None:
    """numpy.float32 would reach Boost as a type error; the wrapper names the field instead."""
    r = R1AdRss(load_params("paper"), lib)
    with pytest.raises(ExternalError, match="v_ego_mps: ad-rss takes float64 only"):
        r.d_safe_m(np.float32(10.0), 0.0)  # type: ignore[arg-type]
    assert r.d_safe_m(np.float64(10.0), 0.0) == 15.5  # 100/8 + 3


def test_ad_rss_subnormal_is_refused_with_a_project_error(lib: AdRss) -> None:
    """ad-rss's physics types count a subnormal double (e.g. 1e-310) as invalid; found by hypothesis."""
    r = R1AdRss(load_params("paper"), lib)
    with pytest.raises(ExternalError, match="v_obs_mps: ad-rss refuses subnormal values"):
        r.d_safe_m(10.0, 1e-310)


def test_ad_rss_internal_range_error_is_a_project_error(lib: AdRss) -> None:
    """accel_max = 2.2250738585072014e-308 (the smallest normal double) makes ad-rss throw
    std::out_of_range internally; the wrapper reports it as ExternalError (found by hypothesis)."""
    p = load_params("rss").replace(rss_accel_max_mps2=2.2250738585072014e-308)
    with pytest.raises(ExternalError, match="IndexError"):
        R1AdRss(p, lib).d_safe_m(1.0, 0.0)


def test_negative_zero_obstacle_speed_is_the_first_case(lib: AdRss) -> None:
    """v_obs = −0.0 (found by hypothesis; ad-rss itself refuses it): 1²/2 − 0 + 1·1 = 1.5 m with
    a_ego = a_obs = 1, ρ = 1."""
    p = load_params("paper").replace(a_ego_mps2=1.0, a_obs_mps2=1.0, delta_brake_s=1.0)
    assert R1AdRss(p, lib).d_safe_m(1.0, -0.0) == Formulas(p).d_safe_m(1.0, -0.0) == 1.5


def test_ad_rss_false_return_raises(lib: AdRss) -> None:
    """A speed above ad-rss's valid range (100 m/s) makes the call return False: an error, not 0."""
    r = R1AdRss(load_params("paper"), lib)
    with pytest.raises(ExternalError, match="returned False"):
        r.d_safe_m(150.0, 0.0)


def test_reduction_refuses_zero_response_time() -> None:
    """ad-rss requires a response time in (0, 10] s; delta_brake_s = 0 is valid here but not there."""
    with pytest.raises(ExternalError, match=r"delta_brake_s = 0\.0"):
        reduction(load_params("paper").replace(delta_brake_s=0.0))


def test_reduction_maps_the_parameters_as_design_section_9_says() -> None:
    """paper: accel 0, brake_min = a_ego = 4, obstacle brake_max = a_obs = 8, ρ = δ = 0.3;
    rss: accel 3.5, ρ = 1."""
    ego, obs = reduction(load_params("paper"))
    assert (ego.accel_max_mps2, ego.brake_min_mps2, ego.response_time_s) == (0.0, 4.0, 0.3)
    assert (obs.brake_max_mps2, obs.response_time_s) == (8.0, 0.3)
    ego, _ = reduction(load_params("rss"))
    assert (ego.accel_max_mps2, ego.response_time_s) == (3.5, 1.0)
