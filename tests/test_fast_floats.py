"""The fast guard's vector twins with Python's squares: equal to the scalar twins wherever not flagged."""

from __future__ import annotations

import numpy as np
import pytest

from nsguard_ref.fast.floats import scalar_may_differ
from nsguard_ref.formulas import Formulas
from nsguard_ref.params import load_params


@pytest.mark.parametrize("profile", ["paper", "rss"])
def test_stopping_distance_lanes_not_flagged_equal_the_scalar_twin(profile: str) -> None:
    f = Formulas(load_params(profile))
    rng = np.random.default_rng(7)
    powers_of_two = 2.0 ** np.arange(-20, 6)
    v = np.concatenate([rng.uniform(0.0, 30.0, 200_000), powers_of_two, [0.0, -0.0, 5e-324, 1e-300, 3.0]])
    out, unsure = scalar_may_differ(f.stopping_distance_vec, v)
    ref = np.array(f.stopping_distances_m(v.tolist()))
    plain = f.stopping_distance_vec(v)
    assert (plain.view(np.int64) != ref.view(np.int64)).sum() > 20  # numpy's x*x and pow(x, 2) differ
    differ = out.view(np.int64) != ref.view(np.int64)
    assert not np.any(differ & ~unsure)
    assert unsure.mean() < 0.01  # the squares are Python's: only zero and tiny speeds are left
    if profile == "paper":  # the square's base is the speed itself
        assert unsure[-5:-1].all() and not unsure[-1]  # zero and subnormal speeds: the scalar twin


def test_an_inexact_operation_flags_every_lane() -> None:
    x = np.linspace(1.0, 2.0, 11)
    out, unsure = scalar_may_differ(lambda v: np.exp(v) + 1.0, x)
    assert np.array_equal(out, np.exp(x) + 1.0)
    assert unsure.all()
    out, unsure = scalar_may_differ(lambda v, c: c * v + 1.0, x, 3.0)
    assert np.array_equal(out, 3.0 * x + 1.0) and not unsure.any()
