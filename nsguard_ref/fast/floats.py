r"""Float operations of the fast guard: the reference's scalar arithmetic over arrays, bit for bit.

:func:`scalar_may_differ` evaluates a generated vector twin and flags the lanes where its scalar
twin may still round otherwise (Python's ``x**2`` is libm's ``pow``). The distances R1 measures
(CPython's :func:`math.hypot`) are computed by the compiled lane loop,
:mod:`nsguard_ref.fast.r1_lanes`. The array aliases (:data:`FloatArray`, …) are the package's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "BoolArray",
    "FloatArray",
    "IntArray",
    "ObjArray",
    "scalar_may_differ",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]
ObjArray = npt.NDArray[np.object_]

_MANTISSA: Final = (1 << 52) - 1
_SPLIT: Final = 134217729.0  # 2**27 + 1: Veltkamp's splitter for a lossless float64 square
POW_SURE: Final = 0.375
"""A square ``x*x`` whose exact value lies within this fraction of the gap to the next float in its
direction is taken to be what libm's ``pow(x, 2)`` returns (see :func:`scalar_may_differ`)."""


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
            "add",
            "subtract",
            "multiply",
            "true_divide",
            "negative",
            "positive",
            "absolute",
            "sqrt",
            "maximum",
            "minimum",
            "fmax",
            "fmin",
            "greater",
            "greater_equal",
            "less",
            "less_equal",
            "equal",
            "not_equal",
            "logical_and",
            "logical_or",
            "logical_not",
            "isnan",
            "isfinite",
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
