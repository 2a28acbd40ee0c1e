r"""Float operations of the fast guard: the reference's scalar arithmetic, vectorised bit for bit.

The reference computes distances with :func:`math.hypot`, whose result differs from
``numpy.hypot`` (the C library's) in about one case in two hundred; :func:`math_hypot` is the same
algorithm vectorised, so gates, ties and gaps agree bit for bit. :func:`hypot_le`,
:func:`within_corridor` and :func:`first_min_hypot` decide comparisons of such distances on the
squares where the margin is far above their rounding error and with :func:`math_hypot` elsewhere;
:func:`py_max0` and :func:`py_min` are Python's ``max``/``min`` semantics (NaN handling included)
elementwise; :func:`scalar_may_differ` evaluates a generated vector twin and flags the lanes where
its scalar twin may still round otherwise (Python's ``x**2`` is libm's ``pow``). The array aliases
(:data:`FloatArray`, …) are the package's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "CEIL2",
    "FLOOR2",
    "SCREEN_REL",
    "BoolArray",
    "FloatArray",
    "IntArray",
    "ObjArray",
    "first_min_hypot",
    "hypot_le",
    "math_hypot",
    "py_max0",
    "py_min",
    "scalar_may_differ",
    "within_corridor",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]
ObjArray = npt.NDArray[np.object_]

_MANTISSA: Final = (1 << 52) - 1
_SPLIT: Final = 134217729.0  # 2**27 + 1: Veltkamp's splitter for a lossless float64 square
_DBL_MIN: Final = 2.0**-1022
_TINY_MAX: Final = 2.0**-1024  # below this the power-of-two scale of math.hypot would overflow
SCREEN_REL: Final = 1e-12
"""Relative screening margin, far above the few-ulp error of the squared (fast) forms."""
POW_SURE: Final = 0.375
"""A square ``x*x`` whose exact value lies within this fraction of the gap to the next float in its
direction is taken to be what libm's ``pow(x, 2)`` returns (see :func:`scalar_may_differ`)."""
FLOOR2: Final = 1e-270
"""Squared distances below this are re-decided with :func:`math_hypot`."""
CEIL2: Final = 1e280
"""... and above this (the squares may have overflowed)."""


def _square_exact(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``a*a`` as ``hi + lo`` exactly (Veltkamp split, Dekker product); ``|a| < 2**996``."""
    hi = a * a
    c = a * _SPLIT
    ah = c - a
    np.subtract(c, ah, out=ah)  # the high 26 bits of a
    al = a - ah
    np.multiply(ah, ah, out=c)
    c -= hi
    lo = ah * al
    lo *= 2.0
    lo += c
    np.multiply(al, al, out=c)
    lo += c
    return hi, lo


def math_hypot(x: npt.ArrayLike, y: npt.ArrayLike) -> FloatArray:
    r"""Elementwise :math:`\sqrt{x^2 + y^2}` computed exactly as :func:`math.hypot` computes it.

    The algorithm (CPython's ``vector_norm``): scale by a power of two so the larger magnitude lies
    in [0.5, 1), accumulate the squares losslessly as a double-length sum, take the square root and
    apply one differential (Newton) correction. ``numpy.hypot`` (the C library's) differs from
    :func:`math.hypot` by an ulp in about one case in two hundred; the reference's gates and gaps
    are computed with :func:`math.hypot`, so the fast guard uses this.

    Parameters
    ----------
    x, y
        Arrays (broadcast together), any finite or non-finite float64.

    Returns
    -------
    numpy.ndarray
        Bit-identical to ``math.hypot`` elementwise, except below ``max(|x|, |y|) < 2**-1024``
        (≈ 5.6e-309), where it may differ by one unit in the last place.

    Examples
    --------
    Known answers: the 3-4-5 triangle, and a case where the C library's ``hypot`` rounds the
    other way (``numpy.hypot(-123.41..., 2.96...)`` is one ulp above ``math.hypot``).

    >>> float(math_hypot(3.0, 4.0))
    5.0
    >>> import math
    >>> float(math_hypot(0.1, 0.2)) == math.hypot(0.1, 0.2)
    True
    """
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    shape = bx.shape
    ax = np.abs(bx.reshape(-1))  # 1-D: the fast path works in place
    ay = np.abs(by.reshape(-1))
    mx = np.maximum(ax, ay)
    # Regular: mx is a normal float below 2**1022, so the scale 2**-e (mx = f·2**e, f in [0.5, 1))
    # is a normal float built from mx's exponent bits. NaN, ±inf, zero, subnormal and huge maxima
    # take the general path.
    biased = mx.view(np.int64) >> 52
    irregular = (biased - 1).view(np.uint64) >= 2044
    if not np.any(irregular):
        return _hypot_regular(ax, ay, biased).reshape(shape)
    out = np.empty(mx.shape)
    reg = ~irregular
    if np.any(reg):
        out[reg] = _hypot_regular(ax[reg], ay[reg], biased[reg])
    out[irregular] = _hypot_general(ax[irregular], ay[irregular])
    return out.reshape(shape)


def _hypot_regular(ax: FloatArray, ay: FloatArray, biased: IntArray) -> FloatArray:
    """CPython's ``vector_norm`` for two magnitudes whose maximum is a normal float below 2**1022."""
    scale = ((2045 - biased) << 52).view(np.float64)
    a = ax * scale
    b = ay * scale
    with np.errstate(all="ignore"):
        hi, lo = _square_exact(a)
        csum = hi + 1.0
        frac2 = 1.0 - csum
        frac2 += hi
        frac1 = lo + 0.0
        hi, lo = _square_exact(b)
        s = csum + hi
        np.subtract(csum, s, out=csum)
        csum += hi
        frac2 += csum
        frac1 += lo
        csum = s
        h = csum - 1.0
        t = frac1 + frac2
        h += t
        np.sqrt(h, out=h)
        hi, lo = _square_exact(h)
        s = csum - hi
        np.subtract(csum, s, out=csum)
        csum -= hi
        frac2 += csum
        frac1 -= lo
        np.subtract(s, 1.0, out=s)
        np.add(frac1, frac2, out=t)
        s += t
        np.multiply(h, 2.0, out=t)
        s /= t
        h += s
        h /= scale
    return h


def _hypot_general(ax: FloatArray, ay: FloatArray) -> FloatArray:
    """:func:`math_hypot` for any magnitudes: zero, subnormal, huge, infinite or NaN maxima."""
    mx = np.maximum(ax, ay)
    with np.errstate(all="ignore"):
        tiny = (mx < _TINY_MAX) & (mx > 0.0)
        any_tiny = bool(np.any(tiny))
        if any_tiny:
            ax = np.where(tiny, ax / _DBL_MIN, ax)
            ay = np.where(tiny, ay / _DBL_MIN, ay)
            mx = np.where(tiny, mx / _DBL_MIN, mx)
        _, exp = np.frexp(mx)
        scale = np.ldexp(1.0, -exp)
        hi, lo = _square_exact(ax * scale)
        csum = 1.0 + hi
        frac1 = 0.0 + lo
        frac2 = (1.0 - csum) + hi
        hi, lo = _square_exact(ay * scale)
        s = csum + hi
        frac2 = frac2 + ((csum - s) + hi)
        frac1 = frac1 + lo
        csum = s
        h = np.sqrt(csum - 1.0 + (frac1 + frac2))
        hi, lo = _square_exact(h)
        s = csum - hi
        frac2 = frac2 + ((csum - s) - hi)
        frac1 = frac1 - lo
        csum = s
        h = h + (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
        out = h / scale
        if any_tiny:
            out = np.where(tiny, out * _DBL_MIN, out)
        out = np.where(mx == 0.0, 0.0, out)
        bad = ~np.isfinite(ax) | ~np.isfinite(ay)
        if np.any(bad):
            inf = np.isinf(ax) | np.isinf(ay)
            out = np.where(inf, np.inf, np.where(bad, np.nan, out))
    result: FloatArray = out
    return result


def hypot_le(ex: FloatArray, ey: FloatArray, d2: FloatArray, bound: float | FloatArray) -> BoolArray:
    """``math.hypot(ex, ey) <= bound`` exactly; ``d2 = ex*ex + ey*ey`` decides the clear cases."""
    b = np.asarray(bound, dtype=np.float64)
    b2 = b * b
    with np.errstate(all="ignore"):
        unsure = (np.abs(d2 - b2) <= 4.0 * SCREEN_REL * b2 + FLOOR2) | ~(d2 <= CEIL2) | ~(b2 <= CEIL2)
    out: BoolArray = d2 <= b2
    if np.any(unsure):
        idx = np.nonzero(unsure)
        bb = np.broadcast_to(b, d2.shape)[idx]
        out[idx] = math_hypot(ex[idx], ey[idx]) <= bb
    return out


def within_corridor(
    ex: FloatArray, ey: FloatArray, d2: FloatArray, half_width_m: FloatArray, corridor_m: float
) -> BoolArray:
    """Not ``math.hypot(ex, ey) - half_width_m > corridor_m``: the reference's gate (Eq. 6), exactly.

    The distance to the obstacle's near side is compared with the corridor half-width. Decided
    with ``sqrt(d2)`` where the margin to the threshold is far above its few-ulp error, and with
    :func:`math_hypot` (the reference's own arithmetic) elsewhere.
    """
    with np.errstate(all="ignore"):
        fast = np.sqrt(d2)
        side = fast - half_width_m
        margin = SCREEN_REL * (fast + half_width_m + corridor_m) + 1e-130
        unsure = ~(np.abs(side - corridor_m) > margin) | ~(d2 <= CEIL2)
    out: BoolArray = ~(side > corridor_m)
    if np.any(unsure):
        idx = np.nonzero(unsure)
        out[idx] = ~(math_hypot(ex[idx], ey[idx]) - half_width_m[idx] > corridor_m)
    return out


def first_min_hypot(ex: FloatArray, ey: FloatArray, valid: BoolArray) -> IntArray:
    """Per column, the first row minimising ``math.hypot(ex, ey)`` over ``valid`` rows; arrays (n, M).

    The reference keeps the first candidate that is strictly nearer (``dist < best``); this returns
    that index. Columns are decided on squared distances when the minimum is clear by a margin far
    above their rounding error; near-ties and extreme magnitudes are re-decided with
    :func:`math_hypot`. NaN distances are never chosen; columns with no valid row return 0.
    """
    with np.errstate(all="ignore"):
        d2 = ex * ex + ey * ey
        d2 = np.where(valid & ~np.isnan(d2), d2, np.inf)
        n, m = d2.shape
        best = d2[0].copy() if n else np.full(m, np.inf)
        idx = np.zeros(m, dtype=np.int64)
        for i in range(1, n):
            nearer = d2[i] < best
            np.copyto(idx, i, where=nearer)
            np.minimum(best, d2[i], out=best)
        if n:
            d2[idx, np.arange(m)] = np.inf
        second = d2.min(axis=0) if n else best
        near = (second <= np.maximum(best * (1.0 + 8.0 * SCREEN_REL), FLOOR2)) | ~(best <= CEIL2)
        unsure = near & valid.any(axis=0)  # a column without a valid row has nothing to choose
    if np.any(unsure):
        cols = np.nonzero(unsure)[0]
        h = math_hypot(ex[:, cols], ey[:, cols])
        h = np.where(valid[:, cols] & ~np.isnan(h), h, np.inf)
        idx[cols] = np.argmin(h, axis=0)
    return idx


def _pow2(a: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Python's ``a**2`` (libm ``pow``) elementwise, and the lanes it was not computed for.

    ``a*a = hi + lo`` exactly (:func:`_square_exact`), and numpy's ``a*a`` is ``hi``, correctly
    rounded. ``pow`` is accurate to well under 0.625 ulp (glibc documents ≤ 0.54 ulp; measured
    here it differs from ``a*a`` only where ``|lo|`` exceeds 0.49 of the gap to the neighbouring
    float), so it returns ``hi`` wherever ``|lo|`` is below :data:`POW_SURE` of that gap; the other
    lanes (about a quarter) are squared by Python itself. Zero, huge, tiny and non-finite ``a``
    are left at ``a*a`` and flagged (Python's ``**`` may raise there).
    """
    mag = np.abs(a)
    with np.errstate(all="ignore"):
        regular = (mag > 2.0**-450) & (mag < 2.0**450)
        hi, lo = _square_exact(mag)  # meaningless where not regular; those lanes are masked out
        bits = hi.view(np.int64)
        ulp = ((bits >> 52) << 52).view(np.float64) * 2.0**-52  # hi is a normal float
        # Below a power of two the gap is half an ulp: those squares are always Python's.
        tie = regular & (~(np.abs(lo) < POW_SURE * ulp) | ((bits & _MANTISSA) == 0))
        out: FloatArray = a * a
    idx = np.nonzero(tie)
    if len(idx[0]):
        out[idx] = [v**2 for v in a[idx].tolist()]
    return out, ~regular


class _ProbeLog:
    """What a :class:`_PowProbe` evaluation records: the flags, and the last square it took."""

    def __init__(self) -> None:
        self.flags: list[BoolArray | bool] = []
        self.last: tuple[FloatArray, FloatArray, BoolArray] | None = None

    def pow2(self, a: FloatArray) -> FloatArray:
        """:func:`_pow2` of ``a``, once for equal bases (a twin squares one base in two branches)."""
        last = self.last
        if last is not None and last[0].shape == a.shape and np.array_equal(last[0], a):
            out, irregular = last[1].copy(), last[2]
        else:
            out, irregular = _pow2(a)
            self.last = (a, out.copy(), irregular)
        self.flags.append(irregular)
        return out


class _PowProbe(np.ndarray):
    """An array that evaluates every ufunc as numpy does, except squares (the twin's ``x**2``
    reaches numpy as ``numpy.square``), which it takes as Python computes them (:func:`_pow2`),
    and records where the result may still differ from the scalar twin's: the lanes :func:`_pow2`
    left, and every lane of any ufunc whose float result is not IEEE-exact."""

    _EXACT: Final = frozenset(
        np.__dict__[n]
        for n in (
            "add", "subtract", "multiply", "true_divide", "negative", "positive", "absolute", "sqrt",
            "maximum", "minimum", "fmax", "fmin", "greater", "greater_equal", "less", "less_equal",
            "equal", "not_equal", "logical_and", "logical_or", "logical_not", "isnan", "isfinite",
        )
    )
    log: _ProbeLog

    def __array_finalize__(self, obj: object) -> None:
        self.log = getattr(obj, "log", None) or _ProbeLog()

    def __array_ufunc__(self, ufunc: np.ufunc, method: str, *inputs: Any, **kwargs: Any) -> Any:
        def plain(x: Any) -> Any:
            return x.view(np.ndarray) if isinstance(x, _PowProbe) else x

        out_arg = kwargs.get("out")
        probes = [x for x in (*inputs, *(out_arg or ())) if isinstance(x, _PowProbe)]
        log = probes[0].log
        if out_arg is not None:
            kwargs["out"] = tuple(plain(x) for x in out_arg)
        if method == "__call__" and out_arg is None and ufunc is np.square and not kwargs:
            out = log.pow2(np.asarray(plain(inputs[0]), dtype=np.float64))
        else:
            if method != "__call__" or out_arg is not None or ufunc not in self._EXACT:
                log.flags.append(True)  # not an operation the scalar twin is known to round the same way
            out = getattr(ufunc, method)(*(plain(x) for x in inputs), **kwargs)
        if isinstance(out, np.ndarray):
            wrapped = out.view(_PowProbe)
            wrapped.log = log
            return wrapped
        return out


def scalar_may_differ(fn: Callable[..., Any], lanes: FloatArray, *args: Any) -> tuple[FloatArray, BoolArray]:
    """``fn(lanes, *args)`` (a generated ``numpy`` twin) with its squares taken as Python takes
    them, and the lanes where its ``math`` twin — the same expression over Python floats — may
    still give another float.

    The two twins apply the same operations in the same order; they can differ only where Python
    calls libm (``x**2`` is ``pow``, numpy squares: :class:`_PowProbe` squares as Python does,
    flagging the lanes it cannot) or where the numpy twin normalises a result (``-0.0 + 0.0``),
    so zero and non-finite results are flagged too, as is every lane when an operation other than
    an IEEE-exact one is met.
    """
    probe = np.asarray(lanes, dtype=np.float64).view(_PowProbe)
    probe.log = _ProbeLog()
    out = np.asarray(fn(probe, *args), dtype=np.float64).view(np.ndarray)
    unsure = (out == 0.0) | ~np.isfinite(out)
    for flag in probe.log.flags:
        unsure = unsure | np.broadcast_to(flag, out.shape)
    return out, unsure


def py_max0(x: FloatArray) -> FloatArray:
    """Python's ``max(0.0, x)`` elementwise (``x`` unless ``x > 0.0`` fails)."""
    out: FloatArray = np.where(x > 0.0, x, 0.0)
    return out


def py_min(a: FloatArray | float, b: FloatArray | float) -> FloatArray:
    """Python's ``min(a, b)`` elementwise: ``a`` unless ``b < a``."""
    out: FloatArray = np.where(np.less(b, a), b, a)
    return out
