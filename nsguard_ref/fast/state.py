"""The fast guard's per-lane memory and output: :class:`FastState` (R1's track) and :class:`BatchDecision`.

:class:`FastState` is the batched :class:`~nsguard_ref.guard.GuardState` (R1's coast/recovery
track and the episode history of every lane); :class:`BatchDecision` the batched
:class:`~nsguard_ref.guard.Decision` (x*, g, the binding rules). :func:`fail_safe_decision` is the
full brake every lane gets when a step raises.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.fast.floats import BoolArray, FloatArray, IntArray, ObjArray
from nsguard_ref.guard import GuardState
from nsguard_ref.rules import RULES, Track

__all__ = ["RULE_NAMES", "BatchDecision", "FastState", "empty_decision", "fail_safe_decision"]

RULE_NAMES: Final[tuple[str, ...]] = tuple(r.name for r in RULES)
"""The rules, in the order of :attr:`BatchDecision.binding`'s columns (``R1`` … ``R5``)."""


@dataclass(frozen=True, eq=False)
class FastState:
    """R1's coast/recovery memory for every lane (the batched :class:`~nsguard_ref.guard.GuardState`).

    Attributes
    ----------
    has_track : (B,) bool
        Whether the lane remembers an obstacle (the reference's ``Track`` is not ``None``).
    gap_m, v_obs_mps : (B,) float64
        The remembered obstacle's gap along the path (already shrunk while coasting), metres, and
        its speed along the path, m/s.
    seen_steps, missing_steps : (B,) int64
        Consecutive steps with an on-path obstacle (confirmed at ``n_confirm``), and steps it has
        been coasted since it vanished.
    steps : (B,) int64
        Steps taken in the lane's current episode history (``GuardState.steps``).
    episode : (B,) object
        The lane's last episode id (str or None); a different id starts the lane afresh.
    velocity_age : (B,) int64
        Steps since the remembered obstacle's speed was measured by radar (``Track.velocity_age``;
        −1 for ``None``): what ``r1_velocity_hold`` reads.
    """

    has_track: BoolArray
    gap_m: FloatArray
    v_obs_mps: FloatArray
    seen_steps: IntArray
    missing_steps: IntArray
    steps: IntArray
    episode: ObjArray
    velocity_age: IntArray

    @classmethod
    def initial(cls, lanes: int) -> FastState:
        """No memory in any of ``lanes`` lanes (the reference's ``GuardState()``)."""
        ep = np.empty(lanes, dtype=object)
        return cls(
            np.zeros(lanes, dtype=bool),
            np.zeros(lanes, dtype=np.float64),
            np.zeros(lanes, dtype=np.float64),
            np.zeros(lanes, dtype=np.int64),
            np.zeros(lanes, dtype=np.int64),
            np.zeros(lanes, dtype=np.int64),
            ep,
            np.full(lanes, -1, dtype=np.int64),
        )

    @classmethod
    def from_guard_states(cls, states: Sequence[GuardState]) -> FastState:
        """Lanes from reference states (R1's ``Track`` is read from ``state.rules["R1"]``)."""
        out = cls.initial(len(states))
        for i, st in enumerate(states):
            tr = st.rules.get("R1")
            out.steps[i] = st.steps
            out.episode[i] = st.episode
            if isinstance(tr, Track):
                out.has_track[i] = True
                out.gap_m[i] = tr.gap_m
                out.v_obs_mps[i] = tr.v_obs_mps
                out.seen_steps[i] = tr.seen_steps
                out.missing_steps[i] = tr.missing_steps
                out.velocity_age[i] = -1 if tr.velocity_age is None else tr.velocity_age
        return out

    @property
    def size(self) -> int:
        return int(self.has_track.shape[0])

    def track(self, i: int) -> tuple[float, float, int, int] | None:
        """Lane ``i``'s track as ``(gap_m, v_obs_mps, seen_steps, missing_steps)``, or ``None``."""
        if not self.has_track[i]:
            return None
        return (
            float(self.gap_m[i]),
            float(self.v_obs_mps[i]),
            int(self.seen_steps[i]),
            int(self.missing_steps[i]),
        )

    def take(self, index: Any) -> FastState:
        """The lanes ``index`` as a new state."""
        return FastState(
            self.has_track[index],
            self.gap_m[index],
            self.v_obs_mps[index],
            self.seen_steps[index],
            self.missing_steps[index],
            self.steps[index],
            self.episode[index],
            self.velocity_age[index],
        )

    @classmethod
    def allocate(cls, lanes: int) -> FastState:
        """A state of ``lanes`` lanes with undefined contents, to be filled by :meth:`put`."""
        return cls(
            np.empty(lanes, dtype=bool),
            np.empty(lanes),
            np.empty(lanes),
            np.empty(lanes, dtype=np.int64),
            np.empty(lanes, dtype=np.int64),
            np.empty(lanes, dtype=np.int64),
            np.empty(lanes, dtype=object),
            np.empty(lanes, dtype=np.int64),
        )

    def put(self, index: slice, part: FastState) -> None:
        """Write ``part`` into the lanes ``index``."""
        for f in _STATE_FIELDS:
            getattr(self, f)[index] = getattr(part, f)


@dataclass(frozen=True, eq=False)
class BatchDecision:
    """The fast guard's output for every lane (the batched :class:`~nsguard_ref.guard.Decision`).

    Attributes
    ----------
    u, s : (B,) float64
        The executed command x* = [u*, s*] (full brake [−1, 0] where the projection failed).
    coll, speed, red, ped, lat : (B,) float64
        The entries of g (paper Eq. 4), 1.0 where a rule is inactive; ``lat`` is s_max in (0, 1].
    binding : (B, 5) bool
        Column j: rule :data:`RULE_NAMES` [j] has a row tight at x* that x0 violated, i.e. the
        rule moved the command. A row that is merely tight (x0 already on its boundary) does not
        make its rule binding.
    intervened : (B,) bool
        x* differs from x0.
    coasting : (B,) bool
        R1's bound came from a coasted (vanished, confirmed) obstacle.
    projection_failed : (B,) bool
        C was empty (possible only with a custom table with lower bounds); fail-safe full brake.
    """

    u: FloatArray
    s: FloatArray
    coll: FloatArray
    speed: FloatArray
    red: FloatArray
    ped: FloatArray
    lat: FloatArray
    binding: BoolArray
    intervened: BoolArray
    coasting: BoolArray
    projection_failed: BoolArray

    @property
    def size(self) -> int:
        return int(self.u.shape[0])

    @property
    def bounds(self) -> dict[str, FloatArray]:
        """The bound arrays by name (``coll``, ``speed``, ``red``, ``ped``, ``lat``)."""
        return {b: getattr(self, b) for b in BOUND_NAMES}

    def binding_names(self, i: int) -> tuple[str, ...]:
        """Lane ``i``'s binding rules, in rule order (the reference's ``Decision.binding``)."""
        return tuple(name for name, on in zip(RULE_NAMES, self.binding[i].tolist(), strict=True) if on)

    def lane(self, i: int) -> dict[str, Any]:
        """Lane ``i`` as plain Python values: command, bounds, binding, intervened, coasting."""
        return {
            "command": {"u": float(self.u[i]), "s": float(self.s[i])},
            "bounds": {b: float(getattr(self, b)[i]) for b in BOUND_NAMES},
            "binding": list(self.binding_names(i)),
            "intervened": bool(self.intervened[i]),
            "coasting": bool(self.coasting[i]),
            "projection_failed": bool(self.projection_failed[i]),
        }

    @classmethod
    def allocate(cls, lanes: int) -> BatchDecision:
        """A decision of ``lanes`` lanes with undefined contents, to be filled by :meth:`put`."""
        rows = np.empty((7, lanes))  # u, s and the five bounds
        flags = np.empty((3, lanes), dtype=bool)  # intervened, coasting, projection_failed
        binding = np.empty((lanes, len(RULE_NAMES)), dtype=bool)
        u, s, coll, speed, red, ped, lat = rows
        return cls(u, s, coll, speed, red, ped, lat, binding, flags[0], flags[1], flags[2])

    def put(self, index: slice, part: BatchDecision) -> None:
        """Write ``part`` into the lanes ``index``."""
        for f in _DECISION_FIELDS:
            getattr(self, f)[index] = getattr(part, f)

    @staticmethod
    def concatenate(parts: Sequence[BatchDecision]) -> BatchDecision:
        """Join decisions of consecutive lane ranges."""
        if len(parts) == 1:
            return parts[0]
        return BatchDecision(*(np.concatenate([getattr(p, f) for p in parts]) for f in _DECISION_FIELDS))


_STATE_FIELDS: Final[tuple[str, ...]] = tuple(FastState.__dataclass_fields__)
_DECISION_FIELDS: Final[tuple[str, ...]] = tuple(BatchDecision.__dataclass_fields__)


def fail_safe_decision(n: int) -> BatchDecision:
    """Full brake in every lane, flagged ``projection_failed`` (the reference re-decides them)."""
    minus, one, no = np.full(n, -1.0), np.ones(n), np.zeros(n, dtype=bool)
    return BatchDecision(
        minus.copy(),
        np.zeros(n),
        minus.copy(),
        minus.copy(),
        minus.copy(),
        minus.copy(),
        one,
        np.zeros((n, len(RULE_NAMES)), dtype=bool),
        np.ones(n, dtype=bool),
        no.copy(),
        np.ones(n, dtype=bool),
    )


def empty_decision() -> BatchDecision:
    """A decision of no lanes (the step of an empty batch)."""
    f, bools = np.zeros(0), np.zeros(0, dtype=bool)
    return BatchDecision(f, f, f, f, f, f, f, np.zeros((0, len(RULE_NAMES)), dtype=bool), bools, bools, bools)
