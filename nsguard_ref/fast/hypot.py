r"""CPython's :func:`math.hypot`, compiled (numba), and the compiler settings of the fast guard's loops.

The reference measures every distance with :func:`math.hypot`, whose result differs from the C
library's ``hypot`` (numpy's) by an ulp in about one case in two hundred; :func:`hypot` is
CPython's algorithm (``vector_norm``: scale by a power of two, accumulate the squares losslessly
as a double-length sum, one square root and one differential correction), compiled for the lane
loops of :mod:`nsguard_ref.fast.r1_lanes`; :func:`math_hypot` applies it elementwise to arrays.
:func:`compiled` is numba's ``njit`` with this package's settings.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any, Final, TypeVar, cast

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core.errors import NumbaPerformanceWarning
from numba.extending import intrinsic

from nsguard_ref.fast.floats import FloatArray

__all__ = ["compiled", "hypot", "math_hypot"]

_DBL_MIN: Final = 2.0**-1022
_SPLIT: Final = 134217729.0  # 2**27 + 1: Veltkamp's splitter for a lossless float64 square

_F = TypeVar("_F", bound=Callable[..., Any])


def compiled(*, inline: bool = False, optimised: bool = False) -> Callable[[_F], _F]:
    """numba's ``njit`` as this package uses it: cached beside the source, releasing the GIL, IEEE
    arithmetic (no fast-math: no reassociation, no contraction to fused multiply-add), division by
    zero as IEEE (``error_model="numpy"``; the reference's divisions are guarded anyway).

    ``inline`` inlines a helper into its callers (a call passing arrays costs reference counting).
    ``optimised`` compiles through numba's parallel pipeline (``parallel=True``) although the
    function has no parallel loop (no ``prange``, no array expression: it runs on the calling
    thread, so callers may run it on several threads at once); here that pipeline gives the lane
    loop code about three times faster than the default one, with the same arithmetic (the
    results are bit-identical) — the warning numba gives for a parallel function with nothing to
    parallelise is silenced for these functions only.
    """

    def wrap(fn: _F) -> _F:
        if inline:
            jit = njit(cache=True, nogil=True, error_model="numpy", inline="always")
        elif optimised:
            jit = njit(cache=True, nogil=True, error_model="numpy", parallel=True)
            warnings.filterwarnings(
                "ignore",
                message=rf"(?s).*parallel=True.*no transformation.*\b{fn.__name__}\b",
                category=NumbaPerformanceWarning,
            )
        else:
            jit = njit(cache=True, nogil=True, error_model="numpy")
        return cast("_F", jit(fn))

    return wrap


def _bits_impl(typingctx: object, x: types.Float) -> tuple[object, object]:  # pragma: no cover
    """The IEEE bits of a float64 as an int64 (a bit cast, no conversion)."""
    sig = types.int64(types.float64)

    def codegen(context: object, builder: ir.IRBuilder, signature: object, args: list[ir.Value]) -> ir.Value:
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


def _from_bits_impl(typingctx: object, x: types.Integer) -> tuple[object, object]:  # pragma: no cover
    """The float64 whose IEEE bits are the int64 ``x`` (a bit cast)."""
    sig = types.float64(types.int64)

    def codegen(context: object, builder: ir.IRBuilder, signature: object, args: list[ir.Value]) -> ir.Value:
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_bits: Any = intrinsic(_bits_impl)
_from_bits: Any = intrinsic(_from_bits_impl)


@compiled()
def _square_exact(a: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """``a*a`` as ``hi + lo`` exactly (Veltkamp split, Dekker product); ``|a| < 2**996``."""
    hi = a * a
    c = a * _SPLIT
    ah = c - (c - a)
    al = a - ah
    lo = ((ah * al) * 2.0 + (ah * ah - hi)) + al * al
    return hi, lo


@compiled()
def _vector_norm(ax: float, ay: float, mx: float) -> float:  # pragma: no cover - compiled
    """CPython's ``vector_norm`` for two finite magnitudes with maximum ``mx > 0``."""
    biased = _bits(mx) >> 52
    if 1 <= biased <= 2044:  # a normal float below 2**1022: 2**-e (frexp's e) from its exponent bits
        scale = _from_bits((2045 - biased) << 52)
    else:
        _, max_e = math.frexp(mx)
        if max_e < -1023:  # ldexp(1.0, -max_e) would overflow: lift subnormals, as CPython does
            return _DBL_MIN * _vector_norm(ax / _DBL_MIN, ay / _DBL_MIN, mx / _DBL_MIN)
        scale = math.ldexp(1.0, -max_e)
    hi, lo = _square_exact(ax * scale)
    csum = hi + 1.0
    frac2 = (1.0 - csum) + hi
    frac1 = lo + 0.0
    hi, lo = _square_exact(ay * scale)
    s = csum + hi
    frac2 += (csum - s) + hi
    frac1 += lo
    csum = s
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _square_exact(h)
    s = csum - hi
    frac2 += (csum - s) - hi
    frac1 -= lo
    csum = s
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    out: float = h / scale
    return out


@compiled()
def hypot(x: float, y: float) -> float:  # pragma: no cover - compiled
    r""":math:`\sqrt{x^2 + y^2}` computed as :func:`math.hypot` computes it (CPython's algorithm).

    Scale by a power of two so the larger magnitude lies in [0.5, 1), accumulate the squares
    losslessly as a double-length sum, take the square root and apply one differential (Newton)
    correction; infinities win over NaN, NaN over finite values, as in CPython.
    """
    ax = abs(x)
    ay = abs(y)
    mx = 0.0
    if ax > mx:
        mx = ax
    if ay > mx:
        mx = ay
    if math.isinf(mx):
        return mx
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    if mx == 0.0:
        return mx
    return _vector_norm(ax, ay, mx)


@compiled()
def _hypot_flat(x: FloatArray, y: FloatArray, out: FloatArray) -> None:  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        out[i] = hypot(x[i], y[i])


def math_hypot(x: object, y: object) -> FloatArray:
    """Elementwise :func:`hypot` of two arrays (broadcast together): :func:`math.hypot`, bit for bit.

    Examples
    --------
    >>> float(math_hypot(3.0, 4.0))
    5.0
    >>> import math
    >>> float(math_hypot(0.1, 0.2)) == math.hypot(0.1, 0.2)
    True
    """
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    out = np.empty(bx.shape)
    _hypot_flat(np.ascontiguousarray(bx).reshape(-1), np.ascontiguousarray(by).reshape(-1), out.reshape(-1))
    return out
