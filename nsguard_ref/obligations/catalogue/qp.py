"""Obligations on the projection (paper Eqs. 10-11), built from the rules table
(:mod:`~nsguard_ref.obligations.qp_terms`): feasibility, optimality, the clamp, non-expansiveness
and the certificate (``qp.*``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import z3

import nsguard_ref.obligations.qp_terms as qp
from nsguard_ref.obligations.builder import Builder
from nsguard_ref.obligations.catalogue.stages import proposal
from nsguard_ref.obligations.model import Obligation
from nsguard_ref.paper_refs import covers


def _qp_feasible(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    return qp.in_set(qp.clamp(proposal(b), g), g)


def _qp_optimal(b: Builder) -> z3.BoolRef:
    """Compositional: the projection argument over the shipped rows, its identity and row signs
    entering as instances of qp.projection_identity.m<rows> and qp.kkt_row_signs."""
    bounds = qp.bound_symbols(b)
    g = qp.rhs({name: b.var(sym) for name, sym in bounds.items()})
    x0_sym = (b.scene("u0", -1.0, 1.0), b.scene("s0", -1.0, 1.0))
    x0 = (b.var(x0_sym[0]), b.var(x0_sym[1]))
    cert = qp.certified(b, qp.augmented(), g, x0, "")
    y, y_sym = qp.point(b, "y")
    arg = qp.projection_argument(
        b, qp.rows_sym(), qp.rhs_sym(bounds), x0_sym, cert.x_sym, cert.lam_sym, y_sym
    )
    b.lemma(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", arg.identity)
    for fact in arg.rows:
        b.lemma("qp.kkt_row_signs", fact)
    return z3.Implies(qp.in_set(y, g), arg.dist_x <= arg.dist_y)


def _qp_identity(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    x0 = proposal(b)
    x = qp.kkt(b, x0, g, "")
    b.assume(qp.in_set(x0, g))
    return z3.And(x[0] == x0[0], x[1] == x0[1])


def _qp_never_widens(b: Builder) -> z3.BoolRef:
    loose = qp.bound_inputs(b)
    tight = qp.bound_inputs(b, "_tight")
    for name in loose:
        b.assume(tight[name] <= loose[name])
    x0 = (b.var(b.scene("u0")), b.var(b.scene("s0")))  # any proposal, inside U or not
    x = qp.kkt(b, x0, qp.rhs(tight), "")
    return z3.And(qp.rules_hold(x, tight), qp.rules_hold(x, loose), qp.in_box(x))


def _qp_only_slows(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    x0 = proposal(b)
    x = qp.kkt(b, x0, g, "")
    return z3.And(x[0] <= x0[0], x[1] * x[1] <= x0[1] * x0[1])


def _two_arguments(
    b: Builder, rows: Any, rhs: Any, a: Any, c: Any, p: Any, q: Any, lam_p: Any, lam_q: Any
) -> tuple[qp.ProjectionArgument, qp.ProjectionArgument]:
    """The projection argument for p (of a) against q, and for q (of c) against p."""
    first = qp.projection_argument(b, rows, rhs, a, p, lam_p, q, "_1")
    second = qp.projection_argument(b, rows, rhs, c, q, lam_q, p, "_2")
    return first, second


def _qp_non_expansive(b: Builder) -> z3.BoolRef:
    """Compositional: the projection argument of each certified point against the other (their
    identities and row signs as lemmas) and qp.firm_identity."""
    bounds = qp.bound_symbols(b)
    g = qp.rhs({name: b.var(sym) for name, sym in bounds.items()})
    a_sym = (b.scene("u0_a", -1.0, 1.0), b.scene("s0_a", -1.0, 1.0))
    c_sym = (b.scene("u0_b", -1.0, 1.0), b.scene("s0_b", -1.0, 1.0))
    pa = qp.certified(b, qp.augmented(), g, (b.var(a_sym[0]), b.var(a_sym[1])), "_a")
    pc = qp.certified(b, qp.augmented(), g, (b.var(c_sym[0]), b.var(c_sym[1])), "_b")
    rows, rhs = qp.rows_sym(), qp.rhs_sym(bounds)
    first, second = _two_arguments(b, rows, rhs, a_sym, c_sym, pa.x_sym, pc.x_sym, pa.lam_sym, pc.lam_sym)
    for arg in (first, second):
        b.lemma(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", arg.identity)
        for fact in arg.rows:
            b.lemma("qp.kkt_row_signs", fact)
    firm, dist_ac = qp.firm_identity(b, a_sym, c_sym, pa.x_sym, pc.x_sym, first, second)
    b.lemma("qp.firm_identity", firm)
    return first.dist_yx <= dist_ac


def _qp_firm_identity(b: Builder) -> z3.BoolRef:
    """qp.firm_identity's statement over free points (the two arguments' definitions, no
    certificate: an algebraic identity)."""
    a, c, p, q = (qp.point(b, n)[1] for n in ("a", "c", "p", "q"))
    lam = [[b.scene(f"lambda{t}_{i}") for i in range(len(qp.augmented()))] for t in ("_p", "_q")]
    bounds = qp.bound_symbols(b)
    first, second = _two_arguments(b, qp.rows_sym(), qp.rhs_sym(bounds), a, c, p, q, lam[0], lam[1])
    return qp.firm_identity(b, a, c, p, q, first, second)[0]


def _clamp_optimal(xc: qp.Point, x0: qp.Point, y: qp.Point, g: list[z3.ArithRef]) -> z3.BoolRef:
    """The clamp xc of x0 lies in C and no y in C is nearer x0 (qp.clamp_optimal's statement)."""
    return z3.And(qp.in_set(xc, g), z3.Implies(qp.in_set(y, g), qp.sq_dist(xc, x0) <= qp.sq_dist(y, x0)))


def _qp_clamp_axis(b: Builder) -> z3.BoolRef:
    x, lo, hi, y = (b.var(b.scene(n)) for n in ("x", "lo", "hi", "y"))
    return qp.clamp_axis_fact(x, lo, hi, y)


def _qp_clamp_optimal(b: Builder) -> z3.BoolRef:
    """Compositional: the clamp lies in C (qp.feasible) and, axis by axis, is no farther from x0
    than any y between that axis's bounds (qp.clamp_axis); C's rows bound each axis of y."""
    g = qp.rhs(qp.bound_inputs(b))
    x0 = proposal(b)
    y = (b.var(b.scene("y_u")), b.var(b.scene("y_s")))
    b.lemma("qp.feasible", qp.in_set(qp.clamp(x0, g), g))
    for axis in (0, 1):
        b.lemma("qp.clamp_axis", qp.clamp_axis_fact(x0[axis], *qp.axis_bounds(g, axis), y[axis]))
    return _clamp_optimal(qp.clamp(x0, g), x0, y, g)


def _qp_clamp(b: Builder) -> z3.BoolRef:
    """Compositional: the clamp is optimal (qp.clamp_optimal, against any y and against the
    certified x), and the projection argument for x against the clamp (its identity and row signs
    as lemmas) leaves no room for a second optimum."""
    bounds = qp.bound_symbols(b)
    g = qp.rhs({name: b.var(sym) for name, sym in bounds.items()})
    x0_sym = (b.scene("u0", -1.0, 1.0), b.scene("s0", -1.0, 1.0))
    x0 = (b.var(x0_sym[0]), b.var(x0_sym[1]))
    xc = qp.clamp(x0, g)
    cert = qp.certified(b, qp.augmented(), g, x0, "")
    c, c_sym = qp.point(b, "c")  # the clamp, named
    b.assume(z3.And(c[0] == xc[0], c[1] == xc[1]))
    y = (b.var(b.scene("y_u")), b.var(b.scene("y_s")))
    b.lemma("qp.clamp_optimal", _clamp_optimal(xc, x0, y, g))
    b.lemma("qp.clamp_optimal", _clamp_optimal(xc, x0, cert.x, g))
    arg = qp.projection_argument(
        b, qp.rows_sym(), qp.rhs_sym(bounds), x0_sym, cert.x_sym, cert.lam_sym, c_sym
    )
    b.lemma(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", arg.identity)
    for fact in arg.rows:
        b.lemma("qp.kkt_row_signs", fact)
    b.assume(arg.dist_y == qp.sq_dist(xc, x0))  # dist_y is |c - x0|^2 by its definition, c = xc
    b.assume(arg.dist_x == qp.sq_dist(cert.x, x0))
    optimal = z3.Implies(qp.in_set(y, g), qp.sq_dist(xc, x0) <= qp.sq_dist(y, x0))
    return z3.And(qp.in_set(xc, g), optimal, cert.x[0] == xc[0], cert.x[1] == xc[1])


def _qp_certificate_is_projection(m: int) -> Callable[[Builder], z3.BoolRef]:
    """Any (x, λ) the certificate predicate accepts is the projection onto a general C (m rows)."""

    def build(b: Builder) -> z3.BoolRef:
        C = qp.general_set(b, m)
        x0, x0_sym = qp.point(b, "x0")
        cert = qp.certified(b, C.rows, C.rhs, x0, "")
        y, y_sym = qp.point(b, "y")
        arg = qp.projection_argument(b, C.rows_sym(), C.rhs_sym(), x0_sym, cert.x_sym, cert.lam_sym, y_sym)
        b.lemma(f"qp.projection_identity.m{m}", arg.identity)
        for fact in arg.rows:
            b.lemma("qp.kkt_row_signs", fact)
        x, competitor = cert.x, C.contains(y)
        different = z3.Or(y[0] != x[0], y[1] != x[1])
        return z3.And(
            qp.in_polytope(C.D, C.g, x),
            qp.in_box(x),
            z3.Implies(competitor, arg.dist_x <= arg.dist_y),
            z3.Implies(z3.And(competitor, different), arg.dist_x < arg.dist_y),
        )

    return build


def _qp_projection_identity(m: int) -> Callable[[Builder], z3.BoolRef]:
    def build(b: Builder) -> z3.BoolRef:
        C = qp.general_set(b, m)
        _, x0 = qp.point(b, "x0")
        _, x = qp.point(b, "x")
        lam = [b.scene(f"lambda_{i}") for i in range(m + len(qp.BOX))]
        _, y = qp.point(b, "y")
        return qp.projection_argument(b, C.rows_sym(), C.rhs_sym(), x0, x, lam, y).identity

    return build


def _qp_kkt_row_signs(b: Builder) -> z3.BoolRef:
    row, b_i, lam = (b.scene("a_u"), b.scene("a_s")), b.scene("b"), b.scene("lambda")
    _, x = qp.point(b, "x")
    _, y = qp.point(b, "y")
    return qp.row_argument(b, row, b_i, lam, x, y, "")[2]


OBLIGATIONS: tuple[Obligation, ...] = (
    Obligation(
        name="qp.feasible",
        covers=covers("Eq. 10"),
        statement="the clamp of x0 lies in C (so C is nonempty and the executed command is feasible)",
        assumptions="x0 in [-1, 1]^2; u-bounds in [-1, 1] and the steering cap in (0, 1] (range.*, "
        "r5.cap_range)",
        build=_qp_feasible,
    ),
    Obligation(
        name="qp.optimal",
        covers=covers("Eq. 11", note="the shipped rules table; the certificate of nsguard_ref/projection.py"),
        statement="a point x the certificate accepts is optimal: |x - x0|^2 <= |y - x0|^2 for all y in C",
        assumptions="x0 in [-1, 1]^2, bounds as for qp.feasible; (x, lambda) satisfies the runtime's "
        "certificate "
        "predicate (nsguard_ref.certificate.holds, lowered to z3) over the shipped rows; "
        f"qp.projection_identity.m{qp.GENERAL_ROWS[0]} and qp.kkt_row_signs enter as lemmas",
        build=_qp_optimal,
        lemmas=(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", "qp.kkt_row_signs"),
    ),
    Obligation(
        name="qp.identity",
        covers=covers("Eq. 11"),
        statement="x0 in C implies the projection is x0 (the guard does not touch a safe proposal)",
        assumptions="as for qp.optimal",
        build=_qp_identity,
    ),
    Obligation(
        name="qp.never_widens",
        covers=covers("Eq. 10", "Eq. 11", note="rules table right-hand sides, the executed command"),
        statement="bounds' <= bounds (each rule's entry) implies the command certified under bounds' "
        "satisfies "
        "every relation of spec/rules.toml under bounds' and under bounds, and lies in U",
        assumptions="any proposal x0 (any real pair, inside U or not); two bound vectors in the ranges of "
        "qp.feasible; (x, lambda) satisfies the certificate predicate under bounds'",
        build=_qp_never_widens,
    ),
    Obligation(
        name="qp.only_slows",
        covers=covers("Eq. 11", note="with the rules table"),
        statement="the projection has u* <= u0 and |s*| <= |s0| (only slows, only straightens)",
        assumptions="as for qp.optimal",
        build=_qp_only_slows,
    ),
    Obligation(
        name="qp.firm_identity",
        covers=covers("Eq. 11", note="a lemma of qp.non_expansive"),
        statement="|a - c|^2 - |p - q|^2 = |(a - c) - (p - q)|^2 + (|q - a|^2 - |p - a|^2 + |p - c|^2 - "
        "|q - c|^2) - 2 |p - q|^2, |q - p|^2 = |p - q|^2 and |(a - c) - (p - q)|^2 >= 0",
        assumptions="any points a, c, p, q (every one free; an algebraic identity)",
        build=_qp_firm_identity,
    ),
    Obligation(
        name="qp.non_expansive",
        covers=covers("Eq. 11"),
        statement="|x*(a) - x*(b)|^2 <= |a - b|^2 for two proposals under the same bounds",
        assumptions="as for qp.optimal, for two proposals a, b; qp.projection_identity.m"
        f"{qp.GENERAL_ROWS[0]}, qp.kkt_row_signs and qp.firm_identity enter as lemmas",
        build=_qp_non_expansive,
        lemmas=(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", "qp.kkt_row_signs", "qp.firm_identity"),
    ),
    Obligation(
        name="qp.clamp_axis",
        covers=covers("Eq. 11", note="axis-aligned D; a lemma of qp.clamp_optimal, one axis"),
        statement="lo <= y <= hi implies (clamp(x, lo, hi) - x)^2 <= (y - x)^2",
        assumptions="any reals x, lo, hi, y (every one free)",
        build=_qp_clamp_axis,
    ),
    Obligation(
        name="qp.clamp_optimal",
        covers=covers("Eq. 11", note="axis-aligned D; a lemma of qp.clamp_equals_projection"),
        statement="the clamp lies in C and is optimal over C: |clamp(x0) - x0|^2 <= |y - x0|^2 for all y "
        "in C",
        assumptions="x0 in [-1, 1]^2, bounds as for qp.feasible; no certificate; qp.feasible and "
        "qp.clamp_axis "
        "enter as lemmas",
        build=_qp_clamp_optimal,
        lemmas=("qp.feasible", "qp.clamp_axis"),
    ),
    Obligation(
        name="qp.clamp_equals_projection",
        covers=covers("Eq. 11", note="axis-aligned D; licenses the fast clamp"),
        statement="the clamp lies in C, is optimal over C, and equals every point the certificate accepts",
        assumptions="as for qp.optimal; qp.clamp_optimal, qp.projection_identity.m"
        f"{qp.GENERAL_ROWS[0]} and qp.kkt_row_signs enter as lemmas",
        build=_qp_clamp,
        lemmas=("qp.clamp_optimal", f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", "qp.kkt_row_signs"),
    ),
    Obligation(
        name="qp.kkt_row_signs",
        covers=covers("Eq. 11", note="a lemma of the certificate's proof, one row"),
        statement="lambda >= 0 and a.y <= b imply lambda (b - a.y) >= 0; lambda = 0 or a.x = b implies "
        "lambda (b - a.x) = 0",
        assumptions="any row a, right-hand side b, multiplier lambda and points x, y (every one free)",
        build=_qp_kkt_row_signs,
    ),
    *[
        Obligation(
            name=f"qp.projection_identity.m{m}",
            covers=covers("Eq. 11", note="a lemma of the certificate's proof, general D"),
            statement="x0 - x - A^T lambda = 0 implies |y - x0|^2 - |x - x0|^2 = |y - x|^2 + "
            "2 sum_i lambda_i (b_i - A_i y) - 2 sum_i lambda_i (b_i - A_i x); |y - x|^2 >= 0, and > 0 "
            "when y != x",
            assumptions=f"A = [D; I; -I] with D any {m}x2 real matrix, b = [g; 1]; x0, x, y and lambda "
            "free (an "
            "algebraic identity: no certificate is assumed)",
            build=_qp_projection_identity(m),
        )
        for m in qp.GENERAL_ROWS
    ],
    *[
        Obligation(
            name=f"qp.certificate_is_projection.m{m}",
            covers=covers("Eq. 11", note="general D; the certificate of nsguard_ref/projection.py"),
            statement="a point x the certificate accepts is the Euclidean projection of x0 onto "
            "C = {x : D x <= g} ∩ U: D x <= g, x in U, |x - x0|^2 <= |y - x0|^2 for every y in C, "
            "and < for every other y in C (the projection is unique)",
            assumptions=f"D any {m}x2 real matrix and g any real vector (every coefficient free), x0 any "
            "real "
            "pair; (x, lambda) satisfies the runtime's certificate predicate "
            "(nsguard_ref.certificate.holds, lowered to z3) over A = [D; I; -I], b = [g; 1]; "
            f"qp.projection_identity.m{m} and qp.kkt_row_signs enter as lemmas",
            build=_qp_certificate_is_projection(m),
            strategies=("preprocess", "default"),
            lemmas=(f"qp.projection_identity.m{m}", "qp.kkt_row_signs"),
        )
        for m in qp.GENERAL_ROWS
    ],
)
"""The projection's obligations, in report order."""
