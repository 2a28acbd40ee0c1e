r"""Exact arithmetic of the projection: inputs as dyadic rationals, feasibility, inward rounding.

The parts of :mod:`nsguard_ref.projection` that need no solver: validating ``D``, ``g`` and a
point; the augmented rows :math:`[D; I_2; -I_2]` and right-hand sides :math:`[g; 1]` exactly as
the certificate predicate (:mod:`nsguard_ref.certificate`) reads them; the exact membership test
:math:`x \in C`; the inward rounding of a rational :math:`x^\star` to a float command; the KKT
solve of one active set, over rationals and, for unit rows, over integers (the dyadic inputs
scaled by one power of two); and the Farkas certificate of an empty :math:`C`. The public names
are re-exported by :mod:`nsguard_ref.projection`, where they are documented for users.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from fractions import Fraction
from operator import itemgetter
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from nsguard_ref.errors import ProjectionError

__all__ = [
    "BOX_ROW_LABELS",
    "INWARD_ULPS",
    "augmented_rhs",
    "augmented_rows",
    "inward_float",
    "inward_radius",
    "is_feasible_exact",
]

BOX_ROW_LABELS: tuple[str, str, str, str] = ("u <= 1", "s <= 1", "-u <= 1", "-s <= 1")
"""Meaning of augmented rows ``m``, ``m+1``, ``m+2``, ``m+3`` (the box :math:`U`)."""

INWARD_ULPS = 8
"""How far, in ulps of its coarser coordinate (:func:`inward_radius`), per coordinate, the
executed float command may lie from the exact
:math:`x^\\star` when its nearest float is outside :math:`C` (see :func:`inward_float`)."""

FloatArray = npt.NDArray[np.float64]
Pair = tuple[Fraction, Fraction]

ONE = Fraction(1)
ZERO = Fraction(0)
BOX_ROWS: tuple[Pair, ...] = ((ONE, ZERO), (ZERO, ONE), (-ONE, ZERO), (ZERO, -ONE))

# --------------------------------------------------------------------------- input validation


def _real_array(name: str, value: object) -> FloatArray:
    """``value`` as a float64 array, or :class:`ProjectionError` naming ``name``."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged nesting and the like
        raise ProjectionError(f"{name}: not a numeric array ({exc})") from exc
    if not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_
    ):
        raise ProjectionError(f"{name}: expected real numbers, got dtype {arr.dtype} ({value!r})")
    out: FloatArray = arr.astype(np.float64)
    if not np.isfinite(out).all():
        bad = np.argwhere(~np.isfinite(out))
        idx = ", ".join(str(int(i)) for i in bad[0])
        raise ProjectionError(f"{name}[{idx}]: must be finite (got {float(out[tuple(bad[0])])!r})")
    return out


def validate_D(D: object) -> FloatArray:
    """``D`` as a finite float array of shape ``(m, 2)``, else a :class:`ProjectionError` naming D."""
    arr = _real_array("D", D)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ProjectionError(
            f"D: expected shape (m, 2) with m >= 0 (use np.zeros((0, 2)) for no rows), got shape {arr.shape}"
        )
    return arr


def validate_vector(name: str, value: object, length: int) -> FloatArray:
    """``value`` as a finite float vector of ``length``, else a :class:`ProjectionError` naming it."""
    arr = _real_array(name, value)
    if arr.shape != (length,):
        raise ProjectionError(f"{name}: expected shape ({length},), got shape {arr.shape}")
    return arr


def exact_point(x: Sequence[float | Fraction]) -> Pair:
    """``x`` (floats or Fractions) as two exact rationals, validated."""
    try:
        n = len(x)
    except TypeError as exc:
        raise ProjectionError(f"x: expected a sequence of 2 numbers, got {x!r}") from exc
    if n != 2:
        raise ProjectionError(f"x: expected 2 entries, got {n} ({x!r})")
    return exact_number("x[0]", x[0]), exact_number("x[1]", x[1])


def exact_number(name: str, v: float | Fraction) -> Fraction:
    """``v`` (a float, converted exactly, or a Fraction) as an exact rational, validated."""
    if isinstance(v, Fraction):
        return v
    try:
        f = float(v)
    except (TypeError, ValueError) as exc:
        raise ProjectionError(f"{name}: not a real number ({v!r})") from exc
    if not math.isfinite(f):
        raise ProjectionError(f"{name}: must be finite (got {f!r})")
    return Fraction(f)


# --------------------------------------------------------------------------- exact arithmetic


def rows_exact(D: FloatArray) -> tuple[Pair, ...]:
    """The rows of ``D`` as pairs of exact rationals (each float is a dyadic rational)."""
    return tuple((Fraction(float(r[0])), Fraction(float(r[1]))) for r in D)


ExactValue = Fraction | int
"""An exact rational as the certificate reads it: an ``int`` when it is integral."""


def literal(v: Fraction) -> ExactValue:
    """``v`` as the certificate writes it: an ``int`` when integral, else the Fraction."""
    return v.numerator if v.denominator == 1 else v


def augmented_rows(D: npt.ArrayLike) -> tuple[tuple[ExactValue, ExactValue], ...]:
    """The rows of :math:`A = [D; I_2; -I_2]` exactly as the certificate predicate reads them.

    Parameters
    ----------
    D
        Constraint matrix, shape ``(m, 2)``, finite.

    Returns
    -------
    tuple
        ``m + 4`` pairs: the rows of ``D`` (each float as its exact rational), then
        :math:`u \\le 1`, :math:`s \\le 1`, :math:`-u \\le 1`, :math:`-s \\le 1`
        (:data:`BOX_ROW_LABELS`). Integral entries are ``int`` s, which the predicate multiplies
        without a rational product. The proof obligations read the rules table through this
        function too, so they are about these very rows.
    """
    rows = rows_exact(validate_D(D)) + BOX_ROWS
    return tuple((literal(a0), literal(a1)) for a0, a1 in rows)


_T = TypeVar("_T")


def augmented_rhs(g: Sequence[_T]) -> tuple[_T | int, ...]:
    """:math:`b = [g; 1; 1; 1; 1]`, the right-hand sides matching :func:`augmented_rows`.

    Generic: ``g`` holds exact rationals at runtime and z3 terms in the proof obligations.
    """
    return (*g, 1, 1, 1, 1)


# A row prepared for cheap exact products: (a0, a1, kind0, kind1, ||a||^2), where kind is 0 for
# a zero coefficient, +1 / -1 for a unit one and 2 otherwise. Axis-aligned rows then cost no
# rational multiplication at all, which is most of the certificate's time.
CompiledRow = tuple[Fraction, Fraction, int, int, Fraction]


def _kind(c: Fraction) -> int:
    return 0 if c == 0 else 1 if c == 1 else -1 if c == -1 else 2


def compile_rows(rows: Sequence[Pair]) -> tuple[CompiledRow, ...]:
    """Each row ``(a0, a1)`` with what the exact checks reuse: the kind of each coefficient
    (0, ±1 or general: products by them are taken without a rational multiply) and ``|a|²``."""
    return tuple((a0, a1, _kind(a0), _kind(a1), a0 * a0 + a1 * a1) for a0, a1 in rows)


def _scaled(kind: int, c: Fraction, v: Fraction) -> Fraction:
    """``c * v`` exactly, without a rational product when ``c`` is 0 or ±1."""
    if kind == 1:
        return v
    if kind == -1:
        return -v
    if kind == 0:
        return ZERO
    return c * v


def _dot(row: CompiledRow, xu: Fraction, xs: Fraction) -> Fraction:
    a0, a1, k0, k1, _ = row
    if k1 == 0:
        return _scaled(k0, a0, xu)
    if k0 == 0:
        return _scaled(k1, a1, xs)
    return _scaled(k0, a0, xu) + _scaled(k1, a1, xs)


def feasible_exact(rows_D: Sequence[CompiledRow], g: Sequence[Fraction], x: Pair) -> bool:
    """Exact check of :math:`x \\in U` and :math:`D x \\le g`."""
    xu, xs = x
    if xu > 1 or xu < -1 or xs > 1 or xs < -1:
        return False
    return all(_dot(row, xu, xs) <= gi for row, gi in zip(rows_D, g, strict=True))


def is_feasible_exact(
    D: npt.ArrayLike, g: Sequence[float] | npt.ArrayLike, x: Sequence[float | Fraction]
) -> bool:
    """Decide :math:`x \\in C = \\{x \\in [-1,1]^2 : D x \\le g\\}` in exact rational arithmetic.

    Parameters
    ----------
    D
        Constraint matrix, shape ``(m, 2)``, finite.
    g
        Bound vector :math:`g(o)`, length ``m``, finite.
    x
        Command :math:`(u, s)` as floats (converted exactly) or :class:`~fractions.Fraction` s.

    Returns
    -------
    bool
        ``True`` iff every row of :math:`D x \\le g` and of :math:`-1 \\le x \\le 1` holds exactly.

    Raises
    ------
    ProjectionError
        If an argument is malformed or not finite (the message names it).

    Examples
    --------
    >>> is_feasible_exact([[1.0, 1.0]], [0.0], [0.5, -0.5])
    True
    >>> is_feasible_exact([[1.0, 1.0]], [0.0], [0.5, -0.25])
    False
    """
    Darr = validate_D(D)
    garr = validate_vector("g", g, Darr.shape[0])
    return feasible_exact(compile_rows(rows_exact(Darr)), [Fraction(float(v)) for v in garr], exact_point(x))


def inward_radius(x: Sequence[float | Fraction], n: int = INWARD_ULPS) -> Fraction:
    """How far, per coordinate, the float command may lie from the exact point ``x``: ``n`` ulps
    of its coarser coordinate (the larger ``ulp`` of the two nearest floats).

    One distance for both coordinates: at a vertex of two coupled rows the feasible floats lie in
    a cone whose width in the finer coordinate is set by a step of the coarser one (with
    ``u ≈ −1`` and ``s ≈ −0.005`` one ulp of ``u`` is 128 ulps of ``s``)."""
    return n * max(Fraction(math.ulp(float(c))) for c in x)


def _float_in(lo: Fraction, hi: Fraction, target: Fraction) -> float | None:
    """The float of ``[lo, hi]`` nearest ``target`` (``target`` in the interval); ``None`` if none."""
    f = float(target)
    if Fraction(f) > hi:
        f = math.nextafter(f, -math.inf)
    elif Fraction(f) < lo:
        f = math.nextafter(f, math.inf)
    return f if lo <= Fraction(f) <= hi else None


def inward_point(
    rows_D: Sequence[CompiledRow], g: Sequence[Fraction], x: Pair, n: int
) -> tuple[float, float] | None:
    """The float point of :math:`C` nearest the exact ``x`` within :func:`inward_radius` (``n`` ulps
    of the coarser coordinate): ``x`` rounded to nearest when that lies in :math:`C`, else the
    closest feasible float pair in the radius; ``None`` when none does."""
    nearest = (float(x[0]), float(x[1]))
    if feasible_exact(rows_D, g, (Fraction(nearest[0]), Fraction(nearest[1]))):
        return nearest
    radius = inward_radius(x, n)
    k = 0 if math.ulp(nearest[0]) >= math.ulp(nearest[1]) else 1  # the coarser coordinate
    f_lo, f_hi = max(x[1 - k] - radius, -ONE), min(x[1 - k] + radius, ONE)
    best: tuple[tuple[Fraction, float, float], tuple[float, float]] | None = None
    coarse: list[float] = []
    for step in (-math.inf, math.inf):  # every float of the coarse coordinate within the radius
        c = nearest[k] if step < 0 else math.nextafter(nearest[k], step)
        while abs(Fraction(c) - x[k]) <= radius:
            coarse.append(c)
            c = math.nextafter(c, step)
    for c in coarse:
        if abs(c) > 1:
            continue
        lo, hi, ok = f_lo, f_hi, True
        for row, gi in zip(rows_D, g, strict=True):  # the fine coordinate's interval, exactly
            a_c, a_f = row[k], row[1 - k]
            rest = gi - a_c * Fraction(c)
            if a_f > 0:
                hi = min(hi, rest / a_f)
            elif a_f < 0:
                lo = max(lo, rest / a_f)
            elif rest < 0:
                ok = False
        if not ok or lo > hi:
            continue
        f = _float_in(lo, hi, min(max(x[1 - k], lo), hi))
        if f is None:
            continue
        pair = (c, f) if k == 0 else (f, c)
        key = ((Fraction(pair[0]) - x[0]) ** 2 + (Fraction(pair[1]) - x[1]) ** 2, pair[0], abs(pair[1]))
        if best is None or key < best[0]:
            best = (key, pair)
    return None if best is None else best[1]


def inward_float(
    D: npt.ArrayLike,
    g: Sequence[float] | npt.ArrayLike,
    x: Sequence[float | Fraction],
    n: int = INWARD_ULPS,
) -> tuple[float, float] | None:
    r"""The float command for an exact point of :math:`C`: its nearest float, rounded inward if needed.

    The executed command must be a pair of floats, and the exact projection :math:`x^\star` is a
    pair of rationals. Rounding each coordinate to the nearest float moves it by at most half an
    ulp, which can put the point outside a row of :math:`D x \le g` that :math:`x^\star` lies on
    when the row couples both coordinates (an axis-aligned row ``u <= g_i`` or ``±s <= g_i`` has a
    float right-hand side, so the nearest float of a point on it is the point itself). The
    command is therefore *rounded inward*: it is the float point of :math:`C` nearest to ``x``
    (exact squared distance), among the float pairs within :func:`inward_radius` (``n`` ulps of
    the coarser coordinate) in each coordinate, ties
    broken toward the smaller ``u`` (braking) and then the smaller ``|s|``.

    Which way is inward. When the nearest float violates a row :math:`a^\top x \le g_i`, the
    chosen point lies on the row's feasible side, i.e. it has moved against the row's outward
    normal :math:`a` from the nearest float: coordinate ``k`` toward :math:`-\operatorname{sign}
    a_k`. For the shipped rows (``u <= g_coll``, ``g_speed``, ``g_red``, ``g_ped``; ``s <= g_lat``,
    ``-s <= g_lat``) that is toward braking (:math:`u \to -1`) and toward zero steer; a box row
    ``±x_k <= 1`` is never violated (``±1`` are floats).

    How far it moves. If only one row :math:`a` of ``D`` passes within an ulp of ``x`` (``x`` on
    one edge of :math:`C`, the usual case), the *corner* pair — each coordinate rounded to the
    float on its side :math:`-\operatorname{sign} a_k` of ``x`` — satisfies
    :math:`a^\top x_c \le a^\top x \le g_i`, every other row and the box; the answer is no
    farther from ``x`` than that corner, so
    :math:`\lVert x_{float} - x \rVert_2 \le \sqrt{\mathrm{ulp}(x_u)^2 + \mathrm{ulp}(x_s)^2}`.
    Near a vertex of two coupled rows the feasible floats lie in a cone with apex ``x`` and may be
    a few ulps of the coarser coordinate away (many ulps of the finer one); a cone too narrow to
    hold a float pair within that radius gives
    ``None`` (the guard then fails safe).

    Parameters
    ----------
    D, g
        As in :func:`is_feasible_exact` (``g`` read as its float values, exactly).
    x
        A point of :math:`C` (floats or :class:`~fractions.Fraction` s), normally
        :attr:`Projection.x_exact`.
    n
        The radius in ulps of the coarser coordinate (>= 1; :func:`inward_radius`).

    Returns
    -------
    tuple of float or None
        The command, in :math:`C` exactly; ``None`` if no float point of :math:`C` lies that close.

    Raises
    ------
    ProjectionError
        If an argument is malformed (the message names it).

    Examples
    --------
    :math:`x = (1/10, 9/10)` on the row :math:`u + s \le 1`: the nearest floats sum to
    :math:`1 + 2^{-55}`; two floats less throttle (closer to ``x`` than one ulp less steer) put it
    inside.

    >>> from fractions import Fraction as F
    >>> is_feasible_exact([[1.0, 1.0]], [1.0], (0.1, 0.9))
    False
    >>> u, s = inward_float([[1.0, 1.0]], [1.0], (F(1, 10), F(9, 10)))
    >>> (u, s) == (math.nextafter(math.nextafter(0.1, 0.0), 0.0), 0.9)
    True
    >>> is_feasible_exact([[1.0, 1.0]], [1.0], (u, s))
    True
    """
    if not (isinstance(n, int) and n >= 1):
        raise ProjectionError(f"n: expected an int >= 1, got {n!r}")
    Darr = validate_D(D)
    garr = validate_vector("g", g, Darr.shape[0])
    rows = compile_rows(rows_exact(Darr))
    return inward_point(rows, [Fraction(float(v)) for v in garr], exact_point(x), n)


def kkt(
    rows: Sequence[CompiledRow], rhs: Sequence[Fraction], x0: Pair, active: tuple[int, ...]
) -> tuple[Pair, tuple[Fraction, ...]] | None:
    """Solve :math:`x + A_S^\\top\\lambda = x_0,\\ A_S x = b_S` exactly; ``None`` if dependent."""
    if not active:
        return x0, ()
    u0, s0 = x0
    if len(active) == 1:
        (i,) = active
        row = rows[i]
        a0, a1, k0, k1, nn = row
        if nn == 0:
            return None
        lam = _dot(row, u0, s0) - rhs[i]
        if nn != 1:
            lam /= nn
        xu = u0 if k0 == 0 else u0 - _scaled(k0, a0, lam)
        xs = s0 if k1 == 0 else s0 - _scaled(k1, a1, lam)
        return (xu, xs), (lam,)
    i, j = active
    a0, a1 = rows[i][:2]
    c0, c1 = rows[j][:2]
    det = a0 * c1 - a1 * c0
    if det == 0:
        return None
    bi, bj = rhs[i], rhs[j]
    xu = (bi * c1 - a1 * bj) / det
    xs = (a0 * bj - c0 * bi) / det
    r0, r1 = u0 - xu, s0 - xs
    return (xu, xs), ((r0 * c1 - c0 * r1) / det, (a0 * r1 - a1 * r0) / det)


_IntRow = tuple[int, int]


def kkt_int(
    rows: Sequence[_IntRow], rhs: Sequence[int], x0: tuple[int, int], act: tuple[int, ...]
) -> tuple[tuple[int, int], tuple[int, ...]] | None:
    """:func:`kkt` for unit rows (coefficients 0 and ±1) on integers; ``None`` if dependent."""
    if not act:
        return x0, ()
    if len(act) == 1:
        a0, a1 = rows[act[0]]
        lam = a0 * x0[0] + a1 * x0[1] - rhs[act[0]]  # ||a|| = 1
        return (x0[0] - a0 * lam, x0[1] - a1 * lam), (lam,)
    i, j = act
    (a0, a1), (c0, c1) = rows[i], rows[j]
    det = a0 * c1 - a1 * c0  # 0 or +-1, so 1/det = det
    if det == 0:
        return None
    bi, bj = rhs[i], rhs[j]
    xu, xs = (bi * c1 - a1 * bj) * det, (a0 * bj - c0 * bi) * det
    r0, r1 = x0[0] - xu, x0[1] - xs
    return (xu, xs), ((r0 * c1 - c0 * r1) * det, (a0 * r1 - a1 * r0) * det)


def getter(idx: tuple[int, ...]) -> Callable[[Sequence[int]], tuple[int, ...]]:
    """``seq -> tuple(seq[i] for i in idx)``, fast (``idx`` non-empty)."""
    if len(idx) == 1:
        (i,) = idx
        return lambda seq: (seq[i],)
    get: Callable[[Sequence[int]], tuple[int, ...]] = itemgetter(*idx)
    return get


def as_dyadic(values: Sequence[float]) -> tuple[list[int], int]:
    """Finite floats as integers over one power of two: ``(n_i, 2^K)`` with ``v_i = n_i / 2^K``
    and ``2^K`` the largest denominator among them and the box's 1."""
    ratios = [v.as_integer_ratio() for v in values]
    k = max(d.bit_length() for _, d in ratios) - 1
    return [n << (k - d.bit_length() + 1) for n, d in ratios], 1 << k


def _det(p: Pair, q: Pair) -> Fraction:
    return p[0] * q[1] - p[1] * q[0]


def find_farkas(
    rows: Sequence[Pair], rhs: Sequence[Fraction]
) -> tuple[tuple[int, ...], tuple[Fraction, ...]] | None:
    """A minimal exact Farkas certificate of emptiness: ``y > 0`` with ``y A_T = 0``, ``y b_T < 0``.

    In the plane a minimal certificate has at most three rows, so subsets of size 1, 2, 3 suffice.
    """
    n = len(rows)
    for i in range(n):
        if rows[i] == (ZERO, ZERO) and rhs[i] < 0:
            return (i,), (ONE,)
    for i, j in itertools.combinations(range(n), 2):
        a, c = rows[i], rows[j]
        aa = a[0] * a[0] + a[1] * a[1]
        ac = a[0] * c[0] + a[1] * c[1]
        if aa == 0 or ac >= 0 or _det(a, c) != 0:
            continue
        scale = -ac / aa  # c = -scale * a with scale > 0
        if scale * rhs[i] + rhs[j] < 0:
            return (i, j), (scale, ONE)
    for i, j, k in itertools.combinations(range(n), 3):
        y = (_det(rows[j], rows[k]), _det(rows[k], rows[i]), _det(rows[i], rows[j]))
        if all(v < 0 for v in y):
            y = (-y[0], -y[1], -y[2])
        if all(v > 0 for v in y) and y[0] * rhs[i] + y[1] * rhs[j] + y[2] * rhs[k] < 0:
            return (i, j, k), y
    return None
