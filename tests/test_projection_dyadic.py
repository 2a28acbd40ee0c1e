"""The integer certificate of unit rows decides exactly as the rational one.

For a table whose rows are all ±u or ±s (the shipped one) the projector scales the floats to
integers by a common power of two and runs the KKT solves and the certificate predicate on them;
with the flag off the same projector takes the rational path. Both must accept the same point,
active set and multipliers, on ordinary and on extreme floats (subnormals, huge magnitudes).
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import InfeasibleError, ProjectionError
from nsguard_ref.projection import Projector


def _float(rng: random.Random) -> float:
    return rng.choice(
        (
            rng.uniform(-1.5, 1.5),
            rng.uniform(-1.0, 1.0),
            0.0,
            -0.0,
            1.0,
            -1.0,
            5e-324,
            -5e-324,
            rng.uniform(-1e-300, 1e-300),
            rng.uniform(-1e300, 1e300),
            float(rng.randint(-3, 3)) / 8.0,
        )
    )


def test_unit_rows_certify_in_integers_as_in_rationals() -> None:
    fast = Projector(TABLE.D)
    slow = Projector(TABLE.D)
    assert fast.unit_rows
    slow._unit_rows = False  # the rational path, same rows
    rng = random.Random(3)
    infeasible = 0
    for _ in range(3000):
        x0 = [_float(rng), _float(rng)]
        lat = abs(_float(rng))
        g = [_float(rng) for _ in range(4)] + [lat, lat]
        hint = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1)]) if rng.random() < 0.3 else None
        try:
            b = slow.certify(x0, g, x_hint=hint)
        except InfeasibleError as exc:  # C empty (a bound below -1): the same answer, the same rows
            with pytest.raises(InfeasibleError) as got:
                fast.certify(x0, g, x_hint=hint)
            assert str(got.value) == str(exc)
            infeasible += 1
            continue
        a = fast.certify(x0, g, x_hint=hint)
        assert (a.x, a.x_exact, a.active, a.multipliers) == (b.x, b.x_exact, b.active, b.multipliers), (x0, g)
        assert a.certificate_method == b.certificate_method and a.candidates_tried == b.candidates_tried
        assert fast.contains(g, a.x) and slow.contains(g, a.x)
    assert 0 < infeasible < 1500


def test_coupled_rows_take_the_rational_path() -> None:
    assert not Projector(np.array([[1.0, 1.0]])).unit_rows
    assert not Projector(np.array([[2.0, 0.0]])).unit_rows


def test_closed_form_certifies_the_same_projection_as_the_solve() -> None:
    """``closed_form=True``: the clamp's active set, accepted by the same predicate, gives the
    solve path's point, and the same multiplier along each coordinate; an empty C still raises
    the solve path's error (the closed form declines and the search names the rows)."""
    quick = Projector(TABLE.D, closed_form=True)
    solve = Projector(TABLE.D)
    rng = random.Random(5)
    closed = infeasible = 0
    for _ in range(800):
        x0 = [_float(rng), _float(rng)]
        lat = _float(rng) if rng.random() < 0.05 else abs(_float(rng))
        g = [_float(rng) for _ in range(4)] + [lat, lat]
        if rng.random() < 0.2:  # ties between rows on the same coordinate
            g[1] = g[0]
        try:
            b = solve.project(x0, g)
        except InfeasibleError as exc:
            with pytest.raises(InfeasibleError) as got:
                quick.project(x0, g)
            assert str(got.value) == str(exc)
            infeasible += 1
            continue
        a = quick.project(x0, g)
        assert (a.x, a.x_exact) == (b.x, b.x_exact), (x0, g)
        assert quick.check_certificate(x0, g, a.x_exact, a.active, a.multipliers) == ()
        # the pull along u and along s (rows on one coordinate may tie; their sum may not differ)
        for k in (0, 1):
            pulls = []
            for p in (a, b):
                rows = (solve._int_rows[i] for i in p.active)
                pulls.append(sum((r[k] * lam for r, lam in zip(rows, p.multipliers, strict=True)), start=0))
            assert pulls[0] == pulls[1], (x0, g, a.active, b.active)
        closed += a.certificate_method == "closed_form"
        if a.certificate_method == "closed_form":
            assert a.backend == "none" and a.candidates_tried == 1
    assert closed > 300 and infeasible > 0


def test_closed_form_declines_what_it_cannot_read() -> None:
    """Inputs that are not finite floats go to the validating path, which names the field."""
    quick = Projector(TABLE.D, closed_form=True)
    g = [0.5, 0.5, 0.5, 0.5, 1.0, 1.0]
    assert quick.project([0.25, 0.0], g).certificate_method == "closed_form"
    assert quick.project((1, 0), g).certificate_method != "closed_form"  # ints: the solve path
    with pytest.raises(ProjectionError, match=r"g\[2\]"):
        quick.project([0.25, 0.0], [0.5, 0.5, math.nan, 0.5, 1.0, 1.0])
    with pytest.raises(ProjectionError, match="x0"):
        quick.project([0.25], g)
    assert not Projector(np.array([[1.0, 1.0]]), closed_form=True)._closed_form  # coupled rows
