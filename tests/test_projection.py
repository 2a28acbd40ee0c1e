"""The exact projection onto C = {x in [-1,1]^2 : D x <= g} (paper Eqs. 10-11).

Every property test has a known-answer twin worked by hand in its docstring. Results are checked
with generic exact checks (feasibility, stationarity, complementarity, dual sign) and against an
independent brute force over the polygon's vertices and edges, never against the code under test.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from functools import partial
from itertools import combinations

import clarabel
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsguard_ref.errors import InfeasibleError, ProjectionError
from nsguard_ref.projection import Projection, Projector, inward_float, is_feasible_exact

Pair = tuple[Fraction, Fraction]

PROPERTY = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW_PROPERTY = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])

finite = partial(st.floats, allow_nan=False, allow_infinity=False, allow_subnormal=False)

# The traction polygon |u|/a + |s|/b <= 1 with a = 0.8, b = 0.5: 1/a = 1.25 and 1/b = 2 are exact.
TRACTION_D = np.array([[1.25, 2.0], [1.25, -2.0], [-1.25, 2.0], [-1.25, -2.0]])
TRACTION_G = [1.0, 1.0, 1.0, 1.0]


# --------------------------------------------------------------------------- exact references


def _augmented(D: np.ndarray, g: Sequence[float]) -> tuple[list[Pair], list[Fraction]]:
    rows = [(Fraction(float(a)), Fraction(float(b))) for a, b in D]
    rows += [(Fraction(1), Fraction(0)), (Fraction(0), Fraction(1))]
    rows += [(Fraction(-1), Fraction(0)), (Fraction(0), Fraction(-1))]
    rhs = [Fraction(float(v)) for v in g] + [Fraction(1)] * 4
    return rows, rhs


def _inside(rows: list[Pair], rhs: list[Fraction], x: Pair) -> bool:
    return all(a * x[0] + b * x[1] <= r for (a, b), r in zip(rows, rhs, strict=True))


def _sqdist(x: Pair, y: Pair) -> Fraction:
    return (x[0] - y[0]) ** 2 + (x[1] - y[1]) ** 2


def brute_force_projection(D: np.ndarray, g: Sequence[float], x0: Sequence[float]) -> Pair:
    """Nearest point of C to x0 by exhaustion, in exact arithmetic, without multipliers.

    The nearest point is x0 itself, or lies on an edge. On the edge's line the nearest point is the
    orthogonal foot of x0; if that foot is outside the segment, the nearest point of the segment is
    an endpoint, i.e. a vertex. So {x0} u {feet} u {vertices}, filtered by feasibility, contains
    the optimum; take the feasible candidate of least squared distance.
    """
    rows, rhs = _augmented(D, g)
    p0 = (Fraction(float(x0[0])), Fraction(float(x0[1])))
    candidates: list[Pair] = [p0]
    for (a, b), r in zip(rows, rhs, strict=True):
        nn = a * a + b * b
        if nn:
            t = (a * p0[0] + b * p0[1] - r) / nn
            candidates.append((p0[0] - t * a, p0[1] - t * b))
    for ((a, b), r), ((c, d), q) in combinations(zip(rows, rhs, strict=True), 2):
        det = a * d - b * c
        if det:
            candidates.append(((r * d - b * q) / det, (a * q - c * r) / det))
    feasible = [x for x in candidates if _inside(rows, rhs, x)]
    assert feasible, "brute force: C is empty"
    return min(feasible, key=lambda x: _sqdist(x, p0))


def assert_kkt_certificate(p: Projection, D: np.ndarray, g: Sequence[float], x0: Sequence[float]):
    """Generic exact checks of a Projection: primal feasibility, stationarity, complementarity,
    dual feasibility, and that the float command is the exact point rounded inward."""
    rows, rhs = _augmented(D, g)
    p0 = (Fraction(float(x0[0])), Fraction(float(x0[1])))
    x = p.x_exact
    assert p.status == "optimal"
    assert _inside(rows, rhs, x), "x* outside C"
    assert len(p.active) == len(p.multipliers) <= 2
    assert all(lam >= 0 for lam in p.multipliers), "negative multiplier"
    for i in p.active:
        a, b = rows[i]
        assert a * x[0] + b * x[1] == rhs[i], f"active row {i} not tight"
    grad = [x[0] - p0[0], x[1] - p0[1]]
    for i, lam in zip(p.active, p.multipliers, strict=True):
        grad[0] += lam * rows[i][0]
        grad[1] += lam * rows[i][1]
    assert grad == [0, 0], "stationarity x - x0 + A_S^T lambda = 0 fails"
    # the float command: the nearest floats of x* when they lie in C, else rounded inward
    nearest = (float(x[0]), float(x[1]))
    assert is_feasible_exact(D, g, p.x)
    assert p.x == (nearest if is_feasible_exact(D, g, nearest) else inward_float(D, g, x))
    assert p.solve_time_s >= 0 and p.certify_time_s >= 0


def coordinate_clamp(x0: Sequence[float], u_max: float, s_max: float) -> tuple[float, float]:
    """The naive clamp u <= u_max, |s| <= s_max (a local stand-in; not the package's clamp)."""
    return (max(-1.0, min(x0[0], u_max, 1.0)), max(-s_max, min(x0[1], s_max)))


# --------------------------------------------------------------------------- strategies


@st.composite
def axis_aligned_problems(draw: st.DrawFn) -> tuple[np.ndarray, list[float], list[float]]:
    """Rows [1,0] u <= g_k (one to three), [0,1] s <= g_s, [0,-1] -s <= g_s; x0 in the box."""
    gu = draw(st.lists(finite(min_value=-1, max_value=1), min_size=1, max_size=3))
    gs = draw(finite(min_value=0, max_value=1, exclude_min=True))
    D = np.array([[1.0, 0.0]] * len(gu) + [[0.0, 1.0], [0.0, -1.0]])
    x0 = [draw(finite(min_value=-1, max_value=1)), draw(finite(min_value=-1, max_value=1))]
    return D, [*gu, gs, gs], x0


@st.composite
def brake_feasible_problems(draw: st.DrawFn, max_rows: int = 4) -> tuple[np.ndarray, list[float]]:
    """Random coupled rows whose C contains full brake (-1, 0): g_i = -D[i,0] + slack, slack >= 0.

    Rounding is monotone, so fl(-a + slack) >= -a = row . (-1, 0) exactly: valid by construction.
    """
    m = draw(st.integers(min_value=0, max_value=max_rows))
    rows: list[list[float]] = []
    g: list[float] = []
    for _ in range(m):
        a = draw(finite(min_value=-2, max_value=2))
        b = draw(finite(min_value=-2, max_value=2))
        slack = draw(finite(min_value=0, max_value=2))
        rows.append([a, b])
        g.append(-a + slack)
    return np.array(rows, dtype=float).reshape(m, 2), g


proposals = st.tuples(finite(min_value=-1.5, max_value=1.5), finite(min_value=-1.5, max_value=1.5))


@given(brake_feasible_problems())
@PROPERTY
def test_strategy_brake_feasible_problems_contain_full_brake(problem) -> None:
    D, g = problem
    assert is_feasible_exact(D, g, (-1.0, 0.0))


# --------------------------------------------------------------------------- known answers


def test_coupled_row_known_answer_projects_to_origin_with_multiplier_half() -> None:
    """D = [[1, 1]], g = [0], x0 = (1/2, 1/2): lambda = (a.x0 - b)/|a|^2 = 1/2, x* = (0, 0)."""
    D = np.array([[1.0, 1.0]])
    p = Projector(D).project([0.5, 0.5], [0.0])
    assert p.x_exact == (Fraction(0), Fraction(0))
    assert p.active == (0,)
    assert p.multipliers == (Fraction(1, 2),)
    assert p.certificate_method == "solver_active_set"
    assert_kkt_certificate(p, D, [0.0], [0.5, 0.5])


def test_proposal_outside_box_projects_to_corner_with_two_multipliers() -> None:
    """Box only (m = 0), x0 = (3, -3): x* = (1, -1); rows u <= 1 (index 0) and -s <= 1 (index 3)
    are active with lambda = x0 - x* components: 3 - 1 = 2 and -(-3 + 1) = 2."""
    D = np.zeros((0, 2))
    p = Projector(D).project([3.0, -3.0], [])
    assert p.x_exact == (Fraction(1), Fraction(-1))
    assert p.active == (0, 3)
    assert p.multipliers == (Fraction(2), Fraction(2))
    assert_kkt_certificate(p, D, [], [3.0, -3.0])


def test_degenerate_segment_set_is_certified_exactly() -> None:
    """u <= -1 with u >= -1 leaves the segment u = -1: x0 = (0.5, 0.25) goes to (-1, 0.25) with
    lambda = 0.5 - (-1) = 3/2 on D[0] (C has no interior, so the solver is at its hardest)."""
    D = np.array([[1.0, 0.0]])
    p = Projector(D).project([0.5, 0.25], [-1.0])
    assert p.x_exact == (Fraction(-1), Fraction(1, 4))
    assert_kkt_certificate(p, D, [-1.0], [0.5, 0.25])
    assert sum(p.multipliers) == Fraction(3, 2)


# --------------------------------------------------------------------------- axis-aligned D


def test_axis_aligned_known_answer_equals_clamp() -> None:
    """u <= 0.25, u <= -0.5, |s| <= 0.5; x0 = (0.75, -0.875): clamp gives (-0.5, -0.5), the
    binding rows are D[1] (lambda = 0.75 + 0.5 = 5/4) and D[3] -s <= 0.5 (lambda = 3/8)."""
    D = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    g = [0.25, -0.5, 0.5, 0.5]
    p = Projector(D).project([0.75, -0.875], g)
    assert p.x_exact == (Fraction(-1, 2), Fraction(-1, 2))
    assert p.active == (1, 3)
    assert p.multipliers == (Fraction(5, 4), Fraction(3, 8))


@given(axis_aligned_problems())
@PROPERTY
def test_axis_aligned_projection_equals_coordinate_clamp_exactly(problem) -> None:
    D, g, x0 = problem
    u_max, s_max = min(g[:-2]), g[-1]
    expected = coordinate_clamp(x0, u_max, s_max)
    p = Projector(D).project(x0, g)
    assert p.x_exact == (Fraction(expected[0]), Fraction(expected[1]))
    assert p.x == expected
    assert_kkt_certificate(p, D, g, x0)


# --------------------------------------------------------------------------- coupled D


def test_traction_polygon_clamp_is_wrong_and_projection_is_exact() -> None:
    """|u|/0.8 + |s|/0.5 <= 1 and x0 = (0.6, 0.4). The clamp to |u| <= 0.8, |s| <= 0.5 leaves
    x0 unchanged although 1.25*0.6 + 2*0.4 = 1.55 > 1. Projecting onto the row a = (5/4, 2),
    b = 1: lambda = (a.x0 - 1)/|a|^2 = 0.55/5.5625 ~ 0.0989, x* = x0 - lambda a ~ (0.476, 0.202),
    computed below from the exact dyadic values of 0.6 and 0.4."""
    x0 = [0.6, 0.4]
    p = Projector(TRACTION_D).project(x0, TRACTION_G)
    clamp = coordinate_clamp(x0, 0.8, 0.5)
    assert clamp == (0.6, 0.4)
    assert not is_feasible_exact(TRACTION_D, TRACTION_G, clamp)
    assert p.x != clamp
    u0, s0 = Fraction(0.6), Fraction(0.4)
    a0, a1 = Fraction(5, 4), Fraction(2)
    lam = (a0 * u0 + a1 * s0 - 1) / (a0 * a0 + a1 * a1)
    assert p.x_exact == (u0 - lam * a0, s0 - lam * a1)
    assert p.active == (0,) and p.multipliers == (lam,)
    assert abs(p.x[0] - 0.4764) < 1e-4 and abs(p.x[1] - 0.2022) < 1e-4
    assert p.x_exact == brute_force_projection(TRACTION_D, TRACTION_G, x0)


@given(proposals)
@PROPERTY
def test_traction_polygon_projection_equals_brute_force(x0) -> None:
    p = Projector(TRACTION_D).project(x0, TRACTION_G)
    assert p.x_exact == brute_force_projection(TRACTION_D, TRACTION_G, x0)
    assert_kkt_certificate(p, TRACTION_D, TRACTION_G, x0)


@given(brake_feasible_problems(), proposals)
@PROPERTY
def test_random_coupled_projection_equals_brute_force(problem, x0) -> None:
    D, g = problem
    p = Projector(D).project(x0, g)
    assert p.x_exact == brute_force_projection(D, g, x0)
    assert_kkt_certificate(p, D, g, x0)


# --------------------------------------------------------------------------- x0 already in C


def test_interior_proposal_known_answer_is_returned_unchanged() -> None:
    """Traction polygon, x0 = (0.25, 0.125): 1.25*0.25 + 2*0.125 = 0.5625 < 1, so x* = x0."""
    p = Projector(TRACTION_D).project([0.25, 0.125], TRACTION_G)
    assert p.x_exact == (Fraction(1, 4), Fraction(1, 8))
    assert p.active == () and p.multipliers == ()


@st.composite
def problems_containing_proposal(
    draw: st.DrawFn, min_slack: float
) -> tuple[np.ndarray, list[float], tuple[float, float]]:
    """x0 with |x0_k| <= 1 - min_slack and rows with g_i >= D[i] . x0 + min_slack (rounded up
    exactly), so x0 is in C, at distance >= min_slack / ||row|| from every edge."""
    box = 1.0 - min_slack
    x0 = (draw(finite(min_value=-box, max_value=box)), draw(finite(min_value=-box, max_value=box)))
    m = draw(st.integers(min_value=0, max_value=4))
    rows: list[list[float]] = []
    g: list[float] = []
    for _ in range(m):
        a, b = draw(finite(min_value=-2, max_value=2)), draw(finite(min_value=-2, max_value=2))
        exact = Fraction(a) * Fraction(x0[0]) + Fraction(b) * Fraction(x0[1]) + Fraction(min_slack)
        gi = float(exact)
        if Fraction(gi) < exact:
            gi = math.nextafter(gi, math.inf)
        rows.append([a, b])
        g.append(gi + draw(finite(min_value=0, max_value=1)))
    return np.array(rows, dtype=float).reshape(m, 2), g, x0


@given(problems_containing_proposal(min_slack=1e-3))
@PROPERTY
def test_proposal_strictly_inside_is_returned_exactly_with_empty_active_set(problem) -> None:
    D, g, x0 = problem
    p = Projector(D).project(x0, g)
    assert p.x_exact == (Fraction(x0[0]), Fraction(x0[1]))
    assert p.active == () and p.multipliers == ()
    assert p.certificate_method == "solver_active_set"


@given(problems_containing_proposal(min_slack=0.0))
@PROPERTY
def test_proposal_in_C_possibly_on_boundary_is_returned_exactly(problem) -> None:
    D, g, x0 = problem
    assert is_feasible_exact(D, g, x0)  # the strategy is valid by construction
    p = Projector(D).project(x0, g)
    assert p.x_exact == (Fraction(x0[0]), Fraction(x0[1]))
    assert all(lam == 0 for lam in p.multipliers)


# --------------------------------------------------------------------------- infeasible C


def test_empty_set_raises_infeasible_error_naming_the_conflicting_rows() -> None:
    """u <= -2 against the box's -u <= 1: 1*(u <= -2) + 1*(-u <= 1) gives 0 <= -1."""
    with pytest.raises(InfeasibleError) as err:
        Projector(np.array([[1.0, 0.0]])).project([0.0, 0.0], [-2.0])
    msg = str(err.value)
    assert "D[0]" in msg and "box -u <= 1" in msg and "<= -1 < 0" in msg


def test_empty_set_of_three_pairwise_compatible_rows_names_all_three() -> None:
    """u >= 0.5, s >= 0.5, u + s <= 0.5: every pair is feasible, the triple is not (Helly);
    the sum of the three rows gives 0 <= -0.5 - 0.5 + 0.5 = -1/2."""
    D = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]])
    g = [-0.5, -0.5, 0.5]
    for pair in combinations(range(3), 2):
        assert Projector(D[list(pair)]).project([0.0, 0.0], [g[i] for i in pair])
    with pytest.raises(InfeasibleError) as err:
        Projector(D).project([0.0, 0.0], g)
    msg = str(err.value)
    assert all(f"D[{i}]" in msg for i in range(3)) and "-1/2 < 0" in msg


def test_infeasible_error_is_a_projection_error() -> None:
    with pytest.raises(ProjectionError):
        Projector(np.array([[0.0, 0.0]])).project([0.0, 0.0], [-1.0])


# --------------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    ("D", "x0", "g", "name"),
    [
        (np.array([[1.0, 0.0]]), [0.0, 0.0], [math.nan], "g[0]"),
        (np.array([[1.0, 0.0]]), [0.0, 0.0], [0.0, 1.0], "g:"),
        (np.array([[1.0, 0.0]]), [0.0, math.inf], [0.0], "x0[1]"),
        (np.array([[1.0, 0.0]]), [0.0], [0.0], "x0:"),
        (np.array([[1.0, 0.0]]), ["a", 0.0], [0.0], "x0:"),
    ],
)
def test_bad_project_arguments_raise_projection_error_naming_them(D, x0, g, name) -> None:
    with pytest.raises(ProjectionError, match=name.replace("[", r"\[")):
        Projector(D).project(x0, g)


@pytest.mark.parametrize(
    ("D", "name"),
    [
        (np.array([1.0, 0.0]), "D: expected shape"),
        (np.ones((2, 3)), "D: expected shape"),
        (np.array([[1.0, math.nan]]), r"D\[0, 1\]"),
        (np.array([[1.0 + 1j, 0.0]]), "D: expected real"),
    ],
)
def test_bad_constraint_matrix_raises_projection_error_naming_it(D, name) -> None:
    with pytest.raises(ProjectionError, match=name):
        Projector(D)


def test_bad_backend_raises_projection_error() -> None:
    with pytest.raises(ProjectionError, match="backend"):
        Projector(np.zeros((0, 2)), backend="osqp")  # type: ignore[arg-type]


def test_is_feasible_exact_known_answers_and_bad_input() -> None:
    """u + s <= 0: (0.5, -0.5) is on the line (feasible); (0.5, -0.25) is 1/4 above it; the
    Fraction (1/3, -1/3) is on it exactly, though its float rounding need not be."""
    D = np.array([[1.0, 1.0]])
    assert is_feasible_exact(D, [0.0], (0.5, -0.5))
    assert not is_feasible_exact(D, [0.0], (0.5, -0.25))
    assert is_feasible_exact(D, [0.0], (Fraction(1, 3), Fraction(-1, 3)))
    assert not is_feasible_exact(np.zeros((0, 2)), [], (1.0, 1.0 + 2**-52))
    with pytest.raises(ProjectionError, match=r"x\[0\]"):
        is_feasible_exact(D, [0.0], (math.nan, 0.0))


# --------------------------------------------------------------------------- certificate fallback


def test_wrong_solver_point_is_repaired_by_neighbour_search() -> None:
    """Box only, x0 = (2, 0.5): x* = (1, 0.5) with u <= 1 active. A hint at the corner (1, 1)
    makes {u <= 1, s <= 1} look active; its KKT solution has lambda_s = 0.5 - 1 < 0, and dropping
    s <= 1 (a neighbour) certifies."""
    P = Projector(np.zeros((0, 2)))
    p = P.certify([2.0, 0.5], [], x_hint=[1.0, 1.0])
    assert p.certificate_method == "neighbour_search"
    assert p.x_exact == (Fraction(1), Fraction(1, 2))
    assert p.active == (0,) and p.multipliers == (Fraction(1),)


def test_far_wrong_solver_point_is_repaired_by_enumeration() -> None:
    """Box only, x0 = (2, 2): x* = (1, 1) with {u <= 1, s <= 1} = {0, 1} active. A hint at the
    opposite corner (-1, -1) starts from {2, 3}; every drop/swap of one row fails, so only the
    enumeration of all subsets finds {0, 1} (lambda = (1, 1))."""
    P = Projector(np.zeros((0, 2)))
    p = P.certify([2.0, 2.0], [], x_hint=[-1.0, -1.0])
    assert p.certificate_method == "enumeration"
    assert p.x_exact == (Fraction(1), Fraction(1))
    assert p.active == (0, 1) and p.multipliers == (Fraction(1), Fraction(1))


def test_wrong_duals_are_repaired() -> None:
    """Traction polygon, x0 = (0.6, 0.4) (answer worked above: row 0 active). Duals that
    point at row 3 and a hint at a vertex still end at the brute-force optimum."""
    P = Projector(TRACTION_D)
    p = P.certify([0.6, 0.4], TRACTION_G, x_hint=[0.8, 0.0], duals=[0, 0, 0, 5, 0, 0, 0, 0])
    assert p.certificate_method in ("neighbour_search", "enumeration")
    assert p.x_exact == brute_force_projection(TRACTION_D, TRACTION_G, [0.6, 0.4])


@given(brake_feasible_problems(), proposals, st.tuples(finite(-1, 1), finite(-1, 1)))
@PROPERTY
def test_any_hint_certifies_the_brute_force_optimum(problem, x0, hint) -> None:
    D, g = problem
    p = Projector(D).certify(x0, g, x_hint=hint)
    assert p.x_exact == brute_force_projection(D, g, x0)
    assert_kkt_certificate(p, D, g, x0)


def test_solver_exception_is_wrapped_and_rescued_by_enumeration(monkeypatch) -> None:
    """A Clarabel that raises must neither leak nor block: the enumeration certifies the traction
    answer (row 0 active) and the status records the error."""

    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("simulated solver crash")

    monkeypatch.setattr(clarabel, "DefaultSolver", broken)
    p = Projector(TRACTION_D).project([0.6, 0.4], TRACTION_G)
    assert p.certificate_method == "enumeration"
    assert p.solver_status.startswith("error: RuntimeError")
    assert math.isnan(p.x_solver[0]) and math.isnan(p.solver_primal_residual)
    assert p.x_exact == brute_force_projection(TRACTION_D, TRACTION_G, [0.6, 0.4])


def test_solver_exception_on_empty_set_still_raises_infeasible(monkeypatch) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("simulated solver crash")

    monkeypatch.setattr(clarabel, "DefaultSolver", broken)
    with pytest.raises(InfeasibleError, match="simulated solver crash"):
        Projector(np.array([[1.0, 0.0]])).project([0.0, 0.0], [-2.0])


# --------------------------------------------------------------------------- backends


def test_cvxpy_problem_is_dpp_for_both_backends() -> None:
    for backend in ("clarabel", "cvxpy"):
        assert Projector(TRACTION_D, backend=backend).problem.is_dcp(dpp=True)


def test_backends_agree_on_known_answer() -> None:
    """Traction polygon at x0 = (0.6, 0.4): both give row 0 with the multiplier worked above."""
    a = Projector(TRACTION_D, backend="clarabel").project([0.6, 0.4], TRACTION_G)
    b = Projector(TRACTION_D, backend="cvxpy").project([0.6, 0.4], TRACTION_G)
    assert (a.x_exact, a.active, a.multipliers) == (b.x_exact, b.active, b.multipliers)
    assert (a.backend, b.backend) == ("clarabel", "cvxpy")
    assert a.certificate_method == b.certificate_method == "solver_active_set"
    assert a.solver_primal_residual < 1e-8 and b.solver_primal_residual < 1e-8
    assert max(abs(u - v) for u, v in zip(a.x_solver, b.x_solver, strict=True)) < 1e-7


@given(brake_feasible_problems(), proposals)
@SLOW_PROPERTY
def test_backends_give_the_same_certified_projection(problem, x0) -> None:
    D, g = problem
    a = Projector(D, backend="clarabel").project(x0, g)
    b = Projector(D, backend="cvxpy").project(x0, g)
    assert a.x_exact == b.x_exact
    assert_kkt_certificate(b, D, g, x0)


def test_projector_is_reusable_across_calls_without_stale_state() -> None:
    """The Clarabel solver is updated in place: alternate two problems and compare to fresh
    projectors (u <= g0 with x0 = (1, 0): x* = (g0, 0))."""
    D = np.array([[1.0, 0.0]])
    P = Projector(D)
    for g0 in (0.5, -0.25, 0.5, 1.0, -1.0):
        assert P.project([1.0, 0.0], [g0]).x_exact == (Fraction(min(g0, 1.0)), Fraction(0))
