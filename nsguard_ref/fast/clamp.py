r"""The fast guard's projection, compiled: the coordinate clamp of an axis-aligned rules table.

For a rules table whose every row constrains one command axis with coefficient ±1 the Euclidean
projection onto C is the clamp (paper Eqs. 10–11); :func:`clamp_lanes` runs it lane by lane: each
bound :math:`g_j = \min(1, \text{rule}_j)` (Python's ``min``: a NaN rule value gives 1), each
row's right-hand side ``const + Σ coef·g`` (in the row's order of terms, as the table states it),
the box ``[lo, hi]`` per axis, the clamped command, the rows that bind (tight at x* and broken by
the proposal) and the fail-safe command (−1, 0) when a box is empty. :class:`FastRows` is the
table's rows as arrays (from :meth:`nsguard_ref.fast.FastGuard`'s row plans).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from nsguard_ref.fast.floats import BoolArray, FloatArray, IntArray
from nsguard_ref.fast.hypot import compiled

__all__ = ["FastRows", "clamp_lanes"]


class FastRows(NamedTuple):
    """An axis-aligned rules table as arrays: row r is ``sign[r]·x[axis[r]] <= rhs_r``.

    ``rhs_r = const[r] + Σ_t coef[r, t]·g[term[r, t]]`` over the first ``n_terms[r]`` terms
    (``term`` indexes the bounds in ``BOUND_NAMES`` order); ``rule[r]`` is the row's rule in
    ``RULE_NAMES`` order.
    """

    rule: IntArray
    axis: IntArray
    sign: FloatArray
    const: FloatArray
    term: IntArray
    coef: FloatArray
    n_terms: IntArray


@compiled(inline=True)
def _np_minimum(a: float, b: float) -> float:  # pragma: no cover - compiled
    """``numpy.minimum`` of two floats (NaN propagates)."""
    return a if (a <= b or a != a) else b


@compiled(inline=True)
def _np_maximum(a: float, b: float) -> float:  # pragma: no cover - compiled
    """``numpy.maximum`` of two floats (NaN propagates)."""
    return a if (a >= b or a != a) else b


@compiled(optimised=True)
def clamp_lanes(
    u0: FloatArray,
    s0: FloatArray,
    rules: FloatArray,
    rows: FastRows,
    g: FloatArray,
    x: FloatArray,
    binding: BoolArray,
    intervened: BoolArray,
    failed: BoolArray,
) -> None:  # pragma: no cover - compiled
    """Bounds and clamp per lane: ``rules`` (5, B) the rules' values, into ``g`` (5, B), the
    command ``x`` (2, B), ``binding`` (B, rules), ``intervened`` and ``failed`` (B)."""
    n_rows = rows.rule.shape[0]
    rhs = np.empty(n_rows)
    for i in range(u0.shape[0]):
        for j in range(rules.shape[0]):
            r = rules[j, i]
            g[j, i] = r if r < 1.0 else 1.0  # Python's min(1.0, r)
        lo0 = -1.0
        lo1 = -1.0
        hi0 = 1.0
        hi1 = 1.0
        for r in range(n_rows):
            acc = 0.0
            for t in range(rows.n_terms[r]):
                acc = acc + rows.coef[r, t] * g[rows.term[r, t], i]
            val = (rows.const[r] + acc) + 0.0
            rhs[r] = val
            if rows.sign[r] > 0.0:
                if rows.axis[r] == 0:
                    hi0 = _np_minimum(hi0, val)
                else:
                    hi1 = _np_minimum(hi1, val)
            elif rows.axis[r] == 0:
                lo0 = _np_maximum(lo0, -val)
            else:
                lo1 = _np_maximum(lo1, -val)
        a = u0[i]
        b = s0[i]
        xu = hi0 if a > hi0 else (lo0 if a < lo0 else a)
        xs = hi1 if b > hi1 else (lo1 if b < lo1 else b)
        moved = xu != a or xs != b
        for k in range(binding.shape[1]):
            binding[i, k] = False
        if lo0 > hi0 or lo1 > hi1:
            failed[i] = True
            intervened[i] = True
            x[0, i] = -1.0
            x[1, i] = 0.0
            continue
        failed[i] = False
        intervened[i] = moved
        x[0, i] = xu
        x[1, i] = xs
        if moved:
            for r in range(n_rows):
                at = xu if rows.axis[r] == 0 else xs
                before = a if rows.axis[r] == 0 else b
                val = rhs[r]
                if rows.sign[r] * at == val and rows.sign[r] * before > val:
                    binding[i, rows.rule[r]] = True
