"""The array conventions of the generated numpy lowering (:mod:`nsguard_ref.generated`).

A stage of a composition can be a constant or depend on only some inputs; over arrays every stage
is given the inputs' broadcast shape, so a rule reads one array per stage whatever the stage's
formula. numpy only: the generated code imports these, and nothing here imports the generated
code.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["as_condition", "as_number"]


def as_number(out: Any, args: tuple[Any, ...]) -> Any:
    """A numeric stage's value as a float64 array of the inputs' broadcast shape."""
    return np.asarray(out, dtype=np.float64) + np.zeros(np.broadcast_shapes(*(np.shape(v) for v in args)))


def as_condition(out: Any, args: tuple[Any, ...]) -> Any:
    """A condition stage's value as a bool array of the inputs' broadcast shape."""
    return np.asarray(out, dtype=np.bool_) & np.ones(
        np.broadcast_shapes(*(np.shape(v) for v in args)), dtype=np.bool_
    )
