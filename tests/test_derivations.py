"""Known answers, computed by hand in each docstring, and symbolic identities of the derivations."""

from __future__ import annotations

import math

import pytest
import sympy as sp

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.formulas import Formulas
from nsguard_ref.params import load_params

F = Formulas(load_params("paper"))
RSS = DERIVATIONS["rss"]


def test_stopping_distance_from_100_kmh_at_6_mps2_is_64_3_m() -> None:
    """v = 100/3.6 = 27.78 m/s; v²/(2·6) = 771.6/12 = 64.30 m, so v_stop(64.3 m, 6) = 27.78 m/s."""
    assert F.v_stop_mps(64.3, 6.0) == pytest.approx(100 / 3.6, abs=0.01)
    assert F.v_stop_mps(-3.0, 6.0) == 0.0  # a passed hazard gives no budget


def test_d_safe_known_answers_both_cases() -> None:
    """a_ego 4, a_obs 8, δ 0.3 (paper profile).

    - v_ego 10, v_obs 0:  100/8 + 10·0.3 = 12.5 + 3 = 15.5 m
    - v_ego 10, v_obs 5:  12.5 − 25/16 + 3 = 13.9375 m
    - v_ego 10, v_obs −5: v_closing 15: 225/8 + 15·0.3 = 28.125 + 4.5 = 32.625 m
    """
    assert F.d_safe_m(10.0, 0.0) == 15.5
    assert F.d_safe_m(10.0, 5.0) == 13.9375
    assert F.d_safe_m(10.0, -5.0) == 32.625


def test_v_allow_known_answers_invert_d_safe() -> None:
    """v_allow(15.5, 0) = 10 (inverse of the first case above).

    gap 0, v_obs 0: v²/8 + 0.3 v = 0 ⇒ v = 0. gap 0, v_obs −5: even v = 0 needs
    25/8 + 1.5 = 4.625 m > 0, so no speed is safe and v_allow = 0.
    gap 10, v_obs 0: v = 4·(−0.3 + sqrt(0.09 + 20/4)) = 4·(−0.3 + 2.25610) = 7.8244 m/s.
    """
    assert F.v_allow_mps(15.5, 0.0) == pytest.approx(10.0, rel=1e-15)
    assert F.v_allow_mps(32.625, -5.0) == pytest.approx(10.0, rel=1e-15)
    assert F.v_allow_mps(0.0, 0.0) == pytest.approx(0.0, abs=1e-15)
    assert F.v_allow_mps(0.0, -5.0) == 0.0
    assert F.v_allow_mps(10.0, 0.0) == pytest.approx(4 * (-0.3 + math.sqrt(0.09 + 5)), rel=1e-14)


def test_template_known_answers() -> None:
    """v_comfort 2: v_stop 8, v_ref 5 ⇒ (8−5)/2 = 1.5 → clip 1; v_stop 4, v_ref 5 ⇒ −0.5;
    v_stop 0, v_ref 10 ⇒ −5 → −1; with u_min −0.3: −5 → −0.3."""
    assert F.template(8.0, 5.0) == 1.0
    assert F.template(4.0, 5.0) == -0.5
    assert F.template(0.0, 10.0) == -1.0
    assert F.template(0.0, 10.0, u_min=-0.3) == -0.3


def test_s_max_known_answers_and_singular_limit() -> None:
    """A 4, L 1.327, g_s 0.36848: A·L/g_s = 14.405. v = 10 ⇒ 14.405/100 = 0.14405;
    v = 3 ⇒ 1.6 → capped to 1; v = 20 ⇒ 0.036 → floor 0.1; v = 0 ⇒ exactly 1."""
    assert F.s_max(10.0) == pytest.approx(4 * 1.327 / (0.36848 * 100), rel=1e-15)
    assert F.s_max(3.0) == 1.0
    assert F.s_max(20.0) == 0.1
    assert F.s_max(0.0) == 1.0
    assert F.s_max(1e-300) == 1.0
    boundary = math.sqrt(4 * 1.327 / 0.36848)  # g_s v² = A L: cap is exactly 1 from both sides
    assert F.s_max(boundary) == pytest.approx(1.0, rel=1e-12)
    assert F.s_max(boundary * (1 + 1e-9)) < 1.0


def test_lateral_acceleration_at_the_cap_is_the_limit() -> None:
    """At v = 10 and s = s_max(10) the small-angle lateral acceleration is A_lat_max = 4."""
    assert F.a_lat_mps2(10.0, F.s_max(10.0)) == pytest.approx(4.0, rel=1e-14)


def test_v_allow_is_the_exact_inverse_of_d_safe_symbolically() -> None:
    d_safe, v_allow = RSS.result("d_safe_rss"), RSS.result("v_allow_rss")
    p = sp.Symbol("p", positive=True)
    same = d_safe.subs(S.v_obs.symbol, p)
    root = v_allow.subs(S.v_obs.symbol, p)
    assert isinstance(root, sp.Max)  # v_allow = max(0, root): the root is the inverse where >= 0
    root = next(a for a in root.args if a != 0)
    assert sp.simplify(same.subs(S.v_ego.symbol, root) - S.gap.symbol) == 0
    # approaching case, where v_allow > 0 (the Max is inactive): d_safe(v_allow) = gap
    clamped = v_allow.subs(S.v_obs.symbol, -p)
    assert isinstance(clamped, sp.Max)
    inner = next(a for a in clamped.args if a != 0)
    back = d_safe.subs(S.v_obs.symbol, -p).subs(S.v_ego.symbol, inner)
    assert sp.simplify(back - S.gap.symbol) == 0


def test_d_safe_is_continuous_at_v_obs_zero() -> None:
    d_safe = RSS.result("d_safe_rss")
    left = d_safe.args[1][0].subs(S.v_obs.symbol, 0)
    right = d_safe.args[0][0].subs(S.v_obs.symbol, 0)
    assert sp.simplify(left - right) == 0


def test_eq7_is_rss_without_acceleration_during_the_delay() -> None:
    assert RSS.result("d_safe") == RSS.result("d_safe_rss").subs(S.a_accel.symbol, 0)


def test_every_step_is_kept_with_text_and_eq7_eq8_are_tagged() -> None:
    tagged = {s.paper_eq for d in DERIVATIONS.values() for s in d.steps}
    assert {7, 8} <= tagged
    for d in DERIVATIONS.values():
        assert len(d.steps) >= 4
        assert all(s.text for s in d.steps)
        for q in d.quantities:
            assert q.unit and q.description


def test_rss_profile_accelerates_during_response_time() -> None:
    """rss profile: ρ = 1 s, a_accel 3.5, brake_min 4, brake_max 8; v_ego 10, v_obs 10:
    10·1 + 3.5/2 + 13.5²/8 − 100/16 = 10 + 1.75 + 22.78125 − 6.25 = 28.28125 m."""
    rss = Formulas(load_params("rss"))
    assert rss.d_safe_m(10.0, 10.0) == pytest.approx(28.28125, rel=1e-15)
    assert rss.v_allow_mps(28.28125, 10.0) == pytest.approx(10.0, rel=1e-14)
