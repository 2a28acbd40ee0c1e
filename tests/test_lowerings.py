"""The four lowerings agree with the sympy source: math, numpy, z3 (and cvxpy/LaTeX structure).

Hypothesis draws inputs inside the valid ranges of ``spec/params.toml``, with the edges the
formulas are most delicate at (gap → 0, v_obs = 0, v → 0) drawn explicitly.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest
import sympy as sp
import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from nsguard_ref import formulas as FM
from nsguard_ref.constraints import BOUND_NAMES, TABLE
from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.lower.agreement import close, compare, sympy_value, z3_value
from nsguard_ref.lower.latex import derivation_latex, to_latex
from nsguard_ref.lower.numeric import Lowered
from nsguard_ref.lower.registry import FORMULAS
from nsguard_ref.lower.z3 import LoweringError, to_z3
from nsguard_ref.params import parameter_info

INFO = parameter_info()


def _param(name: str) -> st.SearchStrategy[float]:
    info = INFO[name]
    assert info.low is not None and info.high is not None
    return st.floats(info.low, info.high, allow_nan=False)


def _edge(low: float, high: float, *edges: float) -> st.SearchStrategy[float]:
    return st.one_of(st.sampled_from(edges), st.floats(low, high, allow_nan=False))


speeds = _edge(0.0, 40.0, 0.0, 1e-9, 5e-324)
obstacle_speeds = _edge(-30.0, 30.0, 0.0, -0.0, 1e-12, -1e-12)
gaps = _edge(0.0, 200.0, 0.0, 1e-12)
distances = _edge(-50.0, 200.0, 0.0, -1e-9)



def _dyadic(low: float, high: float) -> st.SearchStrategy[float]:
    """Multiples of 2**-10 in [low, high], the ends and zero among them.

    ``u_cap`` branches on sums of terms of very different sizes (``delta_brake**2``,
    ``delta_brake*v_ref``, ``d``); at inputs like ``delta_brake = 1e-217`` beside ``dt = 1`` the
    60-digit reference (:func:`~nsguard_ref.lower.agreement.sympy_value`) cannot decide them and z3
    rightly disagrees with it. On this grid every product of the formula is exact in 60 digits.
    """
    k_low, k_high = math.ceil(low * 1024), math.floor(high * 1024)
    ends = [k for k in (k_low, 0, k_high) if k_low <= k <= k_high]
    return st.one_of(st.sampled_from(ends), st.integers(k_low, k_high)).map(lambda k: k / 1024)


def _dyadic_param(name: str) -> st.SearchStrategy[float]:
    info = INFO[name]
    assert info.low is not None and info.high is not None
    return _dyadic(info.low, info.high)


R1_PARAMS = st.tuples(
    _param("a_ego_mps2"), _param("a_obs_mps2"), _param("delta_brake_s"), _param("rss_accel_max_mps2")
)
BIKE_PARAMS = st.tuples(
    _param("wheelbase_m"), _param("steer_gain_rad"), _param("a_lat_max_mps2"), _param("s_floor")
)

CASES: dict[str, st.SearchStrategy[tuple[float, ...]]] = {
    "D_SAFE_RSS": st.tuples(speeds, obstacle_speeds).flatmap(lambda a: R1_PARAMS.map(lambda p: a + p)),
    "V_ALLOW_RSS": st.tuples(gaps, obstacle_speeds).flatmap(lambda a: R1_PARAMS.map(lambda p: a + p)),
    "V_STOP": st.tuples(distances, _param("a_red_mps2")),
    "G_TEMPLATE": st.tuples(speeds, speeds, _param("v_comfort_mps"), st.floats(-1.0, 0.0)),
    "S_MAX": st.tuples(speeds).flatmap(lambda a: BIKE_PARAMS.map(lambda p: a + p)),
    "A_LAT": st.tuples(speeds, st.floats(-1.0, 1.0), _param("wheelbase_m"), _param("steer_gain_rad")),
    "U_CAP": st.tuples(
        _dyadic(0.0, 40.0),
        _dyadic(-50.0, 200.0),
        *(_dyadic_param(p) for p in ("delta_brake_s", "dt_s", "a_brake_max_mps2", "a_throttle_max_mps2")),
    ),
}
"""Inputs of every lowered formula of the registry (:data:`nsguard_ref.lower.registry.FORMULAS`),
keyed by its constant, in its argument order."""

REGISTERED = [f.constant for f in FORMULAS]


def _case(constant: str) -> tuple[Lowered, st.SearchStrategy[tuple[float, ...]]]:
    return getattr(FM, constant), CASES[constant]


def test_every_registered_formula_has_inputs_of_its_arity() -> None:
    """No lowered formula is left out of the agreement tests below (they run over the registry)."""
    assert sorted(CASES) == sorted(REGISTERED)
    for f in FORMULAS:
        assert getattr(FM, f.constant).args == tuple(getattr(S, a).symbol for a in f.args)


@pytest.mark.parametrize("case", REGISTERED)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_math_numpy_and_sympy_agree(case: str, data: st.DataObject) -> None:
    low, strategy = _case(case)
    values = data.draw(strategy)
    result = compare(low, values, with_z3=False)
    assert close(result.scalar, result.exact), result
    assert close(result.vector, result.exact), result


@pytest.mark.parametrize("case", REGISTERED)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_z3_model_value_equals_sympy_value(case: str, data: st.DataObject) -> None:
    low, strategy = _case(case)
    values = data.draw(strategy)
    exact = float(sympy_value(low, values))
    assert close(float(z3_value(low, values)), exact), (values, exact)


def test_numpy_lowering_broadcasts_and_handles_the_v0_branch_without_warnings() -> None:
    v = np.array([0.0, 1.0, 10.0, 40.0])
    with np.errstate(all="raise"):
        out = FM.S_MAX.vector(v, 1.327, 0.36848, 4.0, 0.1)
    assert out.shape == (4,) and out[0] == 1.0 and out[-1] == 0.1


def test_z3_lowering_uses_one_root_per_radicand_and_refuses_unknown_constructs() -> None:
    x = sp.Symbol("x", positive=True)
    _, side = to_z3(sp.sqrt(x) * sp.sqrt(2 * x) + sp.sqrt(x) * sp.sqrt(2 * x), {x: z3.Real("x")})
    assert len(side) == 2  # sqrt(x)·sqrt(2x) merged into one root, shared by both terms
    with pytest.raises(LoweringError, match="sin"):
        to_z3(sp.sin(x), {x: z3.Real("x")})
    with pytest.raises(LoweringError, match="no z3 term"):
        to_z3(x + sp.Symbol("y"), {x: z3.Real("x")})


@settings(max_examples=100, deadline=None)
@given(x=st.tuples(st.floats(-1, 1), st.floats(-1, 1)), g=st.tuples(*[st.floats(-1, 1) for _ in BOUND_NAMES]))
def test_cvxpy_constraints_and_D_are_the_same_rows(x: tuple[float, float], g: tuple[float, ...]) -> None:
    bounds = dict(zip(BOUND_NAMES, g, strict=True))
    var = cp.Variable(2)
    params = {b: cp.Parameter(name=f"g_{b}") for b in BOUND_NAMES}
    cons = TABLE.cvxpy_constraints(var, params)
    var.value = np.array(x)
    for b, p in params.items():
        p.value = bounds[b]
    lhs_minus_rhs = np.array([float(c.args[0].value - c.args[1].value) for c in cons])
    expected = TABLE.D @ np.array(x) - np.array(TABLE.g(bounds))
    np.testing.assert_allclose(lhs_minus_rhs, expected, rtol=0, atol=1e-15)


def test_rules_table_is_axis_aligned_with_r5_on_both_sides() -> None:
    assert TABLE.D.tolist() == [[1, 0], [1, 0], [1, 0], [1, 0], [0, 1], [0, -1]]
    assert TABLE.rows_of("lat") == (4, 5)


def test_latex_uses_the_papers_symbols() -> None:
    for d in DERIVATIONS.values():
        lines = derivation_latex(d)
        assert len(lines) == len(d.steps)
        assert not any("v_ego" in line or "delta_brake" in line for line in lines)
    tex = to_latex(DERIVATIONS["rss"].result("v_allow"))
    assert r"v_\text{obs}" in tex and r"\sqrt" in tex and r"\delta_\text{brake}" in tex
