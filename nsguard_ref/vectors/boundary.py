"""Boundary search: the two adjacent doubles on either side of a rule's activation boundary,
found by bisection over the doubles on the reference itself.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from typing import Any

from nsguard_ref.errors import NsguardError
from nsguard_ref.guard import Decision
from nsguard_ref.vectors.reference import Reference, step_case


def _ordered(x: float) -> int:
    bits = int(struct.unpack("<q", struct.pack("<d", x))[0])
    return bits if bits >= 0 else -(bits & 0x7FFFFFFFFFFFFFFF)


def _unordered(k: int) -> float:
    bits = k if k >= 0 else (-k) | (1 << 63)
    return float(struct.unpack("<d", struct.pack("<Q", bits))[0])


def _flip(pred: Callable[[float], bool], lo: float, hi: float) -> tuple[float, float]:
    """Adjacent doubles ``a < b`` in ``[lo, hi]`` with ``pred(a)`` false and ``pred(b)`` true.

    Bisection over the doubles in order (their bit patterns), so the pair is exact: no double lies
    between them. ``pred`` must be false at ``lo``, true at ``hi`` and flip once in between.
    """
    if pred(lo) or not pred(hi):
        raise NsguardError(f"vectors: no single flip of the predicate in [{lo!r}, {hi!r}]")
    a, b = _ordered(lo), _ordered(hi)
    while b - a > 1:
        mid = (a + b) // 2
        if pred(_unordered(mid)):
            b = mid
        else:
            a = mid
    return _unordered(a), _unordered(b)


def boundary(
    ref: Reference,
    name: str,
    what: str,
    variable: str,
    build: Callable[[float], dict[str, Any]],
    pred: Callable[[Decision], bool],
    lo: float,
    hi: float,
    profile: str = "paper",
    override: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Two step cases one ulp apart on either side of a rule's activation boundary.

    The boundary is found on the reference itself (:func:`_flip`), so the pair straddles it
    exactly whatever the rules' constants; ``what`` says what flips.
    """
    guard = ref.guard(profile, override)

    def holds(x: float) -> bool:
        decision, _ = guard.step(build(x))
        return pred(decision)

    a, b = _flip(holds, lo, hi)
    note = f"{variable} = {a!r} and {b!r} are adjacent doubles (found by bisection on the reference)"
    return [
        step_case(
            ref,
            f"{name}_below",
            f"{what}: not yet at {variable} = {a!r}; {note}.",
            build(a),
            profile,
            override,
        ),
        step_case(
            ref, f"{name}_above", f"{what}: from {variable} = {b!r}; {note}.", build(b), profile, override
        ),
    ]


def bound_of(name: str) -> Callable[[Decision], float]:
    return lambda d: d.bounds[name]
