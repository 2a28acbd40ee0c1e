"""The integer certificate of unit rows decides exactly as the rational one.

For a table whose rows are all ±u or ±s (the shipped one) the projector scales the floats to
integers by a common power of two and runs the KKT solves and the certificate predicate on them;
with the flag off the same projector takes the rational path. Both must accept the same point,
active set and multipliers, on ordinary and on extreme floats (subnormals, huge magnitudes).
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import InfeasibleError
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
