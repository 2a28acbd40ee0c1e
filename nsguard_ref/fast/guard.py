r"""The fast guard's step: :class:`FastGuard` threads R1's track and projects by clamping.

:class:`FastGuard` evaluates the rules of a batch with :class:`~nsguard_ref.fast.kernels.RuleKernels`,
applies R1's coast/recovery state (Algorithm 1 line 3) to every lane, and restricts the proposal.

Projection. For an axis-aligned rules table (every row of D constrains one command axis with
coefficient ±1, which :func:`nsguard_ref.constraints.is_axis_aligned` plus a unit check
establishes at construction) the Euclidean projection onto C is the coordinate clamp; with the
shipped table

.. math::

    u^\star = \min(u_0, g_\text{coll}, g_\text{speed}, g_\text{red}, g_\text{ped}),
    \qquad s^\star = \operatorname{clip}(s_0, -g_\text{lat}, g_\text{lat})
    \qquad \text{(paper Eqs. 10–11)}.

A coupled table is refused with :class:`FastGuardError`: use the reference guard for it.

Stepping. :meth:`FastGuard.step_batch` steps every lane at once and threads a
:class:`~nsguard_ref.fast.state.FastState` (R1's track per lane), so B parallel episodes advance
together; a batch larger than ``chunk_lanes`` is stepped chunk by chunk, the chunks on
``threads`` threads at once (lanes are independent, and numpy's array loops and the compiled R1
release the GIL; the results are the same for any number of threads).
:meth:`FastGuard.run_episode` runs one sequence (the stateless rules for all steps at once, then
the track as a scalar scan).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from nsguard_ref.constraints import BOUND_NAMES, TABLE, RulesTable, is_axis_aligned
from nsguard_ref.errors import NsguardError
from nsguard_ref.fast.batch import SceneBatch, pack
from nsguard_ref.fast.clamp import FastRows, clamp_lanes
from nsguard_ref.fast.floats import BoolArray, FloatArray, IntArray, ObjArray
from nsguard_ref.fast.kernels import Chunk, LaneRules, R1Obstacles, RuleKernels
from nsguard_ref.fast.state import RULE_NAMES, BatchDecision, FastState, empty_decision, fail_safe_decision
from nsguard_ref.formulas import Formulas
from nsguard_ref.guard import GuardState
from nsguard_ref.params import Params, load_params
from nsguard_ref.scene import Scene

__all__ = ["FastGuard", "FastGuardError", "usable_cpus"]


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the platform has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        return max(1, os.cpu_count() or 1)


class FastGuardError(NsguardError):
    """The fast guard cannot serve this configuration (e.g. a coupled rules table)."""


@dataclass(frozen=True)
class _RowPlan:
    """One axis-aligned row ``sign * x[axis] <= rhs`` of the rules table."""

    rule: int
    axis: int
    sign: float
    terms: tuple[tuple[str, float], ...]
    const: float


class FastGuard:
    """The vectorised guard for one parameter profile.

    Parameters
    ----------
    profile
        A profile name in ``spec/params.toml`` (``paper``, ``sampled``, ``rss``) or a resolved
        :class:`~nsguard_ref.params.Params`.
    override
        A TOML file or mapping applied on top of a named profile.
    table
        The rules table; it must be axis-aligned with unit coefficients (else
        :class:`FastGuardError`).
    chunk_lanes
        Lanes evaluated together; chunks keep the temporaries cache-sized.
    threads
        Chunks of one :meth:`step_batch` stepped at once (a batch of at most ``chunk_lanes`` is one
        chunk); by default the CPUs this process may use. The results do not depend on it.
    """

    def __init__(
        self,
        profile: str | Params = "paper",
        *,
        override: str | Path | Mapping[str, Any] | None = None,
        table: RulesTable = TABLE,
        chunk_lanes: int = 32768,
        threads: int | None = None,
    ) -> None:
        if isinstance(profile, Params):
            if override is not None:
                raise FastGuardError("override: give either a Params or a profile name with an override")
            self.params = profile
        else:
            self.params = load_params(profile, override)
        if not (isinstance(chunk_lanes, int) and chunk_lanes > 0):
            raise FastGuardError(f"chunk_lanes: expected a positive int, got {chunk_lanes!r}")
        if threads is None:
            threads = usable_cpus()
        if not (isinstance(threads, int) and not isinstance(threads, bool) and threads > 0):
            raise FastGuardError(f"threads: expected a positive int, got {threads!r}")
        self.threads = threads
        self.formulas = Formulas(self.params)
        self.kernels = RuleKernels(self.params, self.formulas)
        self.table = table
        self.chunk_lanes = chunk_lanes
        self._rows = self._plan(table)
        self._fast_rows = self._as_arrays(self._rows)

    @staticmethod
    def _plan(table: RulesTable) -> tuple[_RowPlan, ...]:
        D = np.asarray(table.D, dtype=np.float64)
        if not is_axis_aligned(D):
            raise FastGuardError(
                "the rules table is not axis-aligned (a row of D constrains both u and s); the fast guard "
                "projects by clamping, which is the exact projection only for axis-aligned rows: use "
                "nsguard_ref.guard.Guard for this table"
            )
        names = list(RULE_NAMES)
        plans: list[_RowPlan] = []
        for i, row in enumerate(table.rows):
            nz = np.nonzero(D[i])[0]
            if len(nz) != 1 or abs(float(D[i, nz[0]])) != 1.0:
                raise FastGuardError(
                    f"rules table row {i} ({row.rule}: {row.relation}): the fast guard needs exactly one "
                    f"coefficient of +1 or -1 per row, got D[{i}] = {D[i].tolist()}"
                )
            if row.rule not in names:
                raise FastGuardError(
                    f"rules table row {i}: unknown rule {row.rule!r} (expected one of {names})"
                )
            terms, const = table.rhs[i]
            plans.append(_RowPlan(names.index(row.rule), int(nz[0]), float(D[i, nz[0]]), terms, const))
        return tuple(plans)

    @staticmethod
    def _as_arrays(plans: tuple[_RowPlan, ...]) -> FastRows:
        """The row plans as the arrays :func:`~nsguard_ref.fast.clamp.clamp_lanes` reads."""
        width = max((len(r.terms) for r in plans), default=0) or 1
        term = np.zeros((len(plans), width), dtype=np.int64)
        coef = np.zeros((len(plans), width))
        for i, r in enumerate(plans):
            for t, (name, c) in enumerate(r.terms):
                term[i, t] = BOUND_NAMES.index(name)
                coef[i, t] = c
        return FastRows(
            np.array([r.rule for r in plans], dtype=np.int64),
            np.array([r.axis for r in plans], dtype=np.int64),
            np.array([r.sign for r in plans], dtype=np.float64),
            np.array([r.const for r in plans], dtype=np.float64),
            term,
            coef,
            np.array([len(r.terms) for r in plans], dtype=np.int64),
        )

    # -- public API -------------------------------------------------------------------------------
    def step_batch(
        self, batch: SceneBatch, state: FastState | None = None
    ) -> tuple[BatchDecision, FastState]:
        """One guard step for every lane (Algorithm 1, vectorised).

        Parameters
        ----------
        batch
            B scenes (:func:`pack`).
        state
            The lanes' R1 memory from the previous step (:meth:`FastState.initial` when ``None``).

        Returns
        -------
        (BatchDecision, FastState)
            The decisions and the next state; the same batches in the same order from the same
            state give the same results.
        """
        n = batch.size
        if state is None:
            state = FastState.initial(n)
        elif state.size != n:
            raise FastGuardError(f"state: has {state.size} lanes, the batch has {n}")
        if n == 0:
            return empty_decision(), state
        if n <= self.chunk_lanes:
            return self._step_chunk(batch, state)
        slices = [slice(lo, min(n, lo + self.chunk_lanes)) for lo in range(0, n, self.chunk_lanes)]
        decision, nxt = BatchDecision.allocate(n), FastState.allocate(n)

        def step(sl: slice) -> None:  # each chunk writes its own lanes of the outputs
            d, st = self._step_chunk(batch.take(sl), state.take(sl))
            decision.put(sl, d)
            nxt.put(sl, st)

        workers = min(self.threads, len(slices))
        if workers > 1:  # chunks are independent; numpy and the compiled loops release the GIL
            with ThreadPoolExecutor(workers, thread_name_prefix="nsguard-fast") as pool:
                for _ in pool.map(step, slices):
                    pass
        else:
            for sl in slices:
                step(sl)
        return decision, nxt

    def run_episode(
        self, scenes: Sequence[Scene] | SceneBatch, state: GuardState | FastState | None = None
    ) -> tuple[BatchDecision, FastState]:
        """Step through one sequence of scenes in order, threading R1's state.

        Every stateless part of the rules is evaluated for all steps at once; only the coast/
        recovery recursion runs step by step (it is a scalar scan), then the coasted bounds and
        the projection are vectorised again.

        Parameters
        ----------
        scenes
            The steps, in order (a sequence of scenes or a packed batch, one step per lane).
        state
            The state before the first step (a reference ``GuardState`` or a one-lane
            :class:`FastState`); none by default.

        Returns
        -------
        (BatchDecision, FastState)
            One decision per step, and the one-lane state after the last step.
        """
        batch = scenes if isinstance(scenes, SceneBatch) else pack(scenes)
        if isinstance(state, GuardState):
            state = FastState.from_guard_states([state])
        st = state if state is not None else FastState.initial(1)
        if st.size != 1:
            raise FastGuardError(f"state: run_episode threads one lane, got {st.size}")
        parts: list[BatchDecision] = []
        if self.params.r1_velocity_hold:  # a detection's speed may come from the step before's track
            for j in range(batch.size):
                d, st = self.step_batch(batch.take(slice(j, j + 1)), st)
                parts.append(d)
            return (BatchDecision.concatenate(parts) if parts else empty_decision()), st
        for lo in range(0, batch.size, self.chunk_lanes):
            with np.errstate(all="ignore"):
                d, st = self._episode_chunk(batch.take(slice(lo, min(batch.size, lo + self.chunk_lanes))), st)
            parts.append(d)
        if not parts:
            return empty_decision(), st
        return BatchDecision.concatenate(parts), st

    def _episode_chunk(self, batch: SceneBatch, st: FastState) -> tuple[BatchDecision, FastState]:
        """Consecutive steps of one episode: stateless rules at once, then the track scan."""
        p = self.params
        chunk = self.kernels.prepare(batch)
        rules = self.kernels.stateless(chunk)
        r1 = rules.r1
        n = batch.size
        found, gaps, vobs = r1.found.tolist(), r1.gap_m.tolist(), r1.v_obs_mps.tolist()
        ages = r1.velocity_age.tolist()
        v_ego = chunk.v.tolist()
        eps: list[Any] = [None] * n if batch.episode is None else batch.episode.tolist()
        has, gap, vo = bool(st.has_track[0]), float(st.gap_m[0]), float(st.v_obs_mps[0])
        seen, missing = int(st.seen_steps[0]), int(st.missing_steps[0])
        steps, episode, age = int(st.steps[0]), st.episode[0], int(st.velocity_age[0])
        coast: list[tuple[int, float, float]] = []
        for j in range(n):  # the reference's GuardState threading and R1 Track update, step by step
            if eps[j] != episode and steps:
                has, steps = False, 0
            if found[j]:
                seen = seen + 1 if has and missing == 0 else 1
                has, gap, vo, missing, age = True, gaps[j], vobs[j], 0, ages[j]
            elif has and seen >= p.n_confirm and missing < p.n_hold:
                gap = gap - v_ego[j] * p.dt_s
                missing += 1
                coast.append((j, gap, vo))
            else:
                has = False
            steps += 1
            episode = eps[j]
        coll = np.where(r1.found, r1.bound, 1.0)
        coasting = np.zeros(n, dtype=bool)
        if coast:
            ci = np.array([c[0] for c in coast], dtype=np.int64)
            v = chunk.v[ci]
            coll[ci] = self.kernels.obstacle_bound(
                np.array([c[1] for c in coast]), np.array([c[2] for c in coast]), v
            )
            coasting[ci] = True
        nxt = FastState(
            np.array([has]),
            np.array([gap if has else 0.0]),
            np.array([vo if has else 0.0]),
            np.array([seen if has else 0], dtype=np.int64),
            np.array([missing if has else 0], dtype=np.int64),
            np.array([steps], dtype=np.int64),
            np.array([episode], dtype=object),
            np.array([age if has else -1], dtype=np.int64),
        )
        return self._restrict(batch, rules, coll, coasting), nxt

    # -- one chunk ----------------------------------------------------------------------------------
    def _step_chunk(self, batch: SceneBatch, state: FastState) -> tuple[BatchDecision, FastState]:
        try:
            with np.errstate(all="ignore"):  # inf/NaN arise only in masked-out or unselected entries
                has = self._continuing(batch, state)
                chunk = self.kernels.prepare(batch, replace(state, has_track=has))
                rules = self.kernels.stateless(chunk)
                coll, coasting, nxt = self._track(chunk, rules.r1, state, has)
                return self._restrict(batch, rules, coll, coasting), nxt
        except Exception:  # never an unchecked command: every lane fails safe, flagged
            return fail_safe_decision(batch.size), state

    @staticmethod
    def _continuing(batch: SceneBatch, state: FastState) -> BoolArray:
        """The lanes whose track carries into this step: those with one, unless the step starts a
        new episode (``GuardState``'s reset on a different episode id)."""
        has = state.has_track
        if np.any(state.steps > 0):
            ep_next = batch.episode if batch.episode is not None else np.empty(batch.size, dtype=object)
            changed = np.asarray(ep_next != state.episode, dtype=bool) & (state.steps > 0)
            if np.any(changed):
                has = has & ~changed
        return has

    def _track(
        self, c: Chunk, r1: R1Obstacles, state: FastState, has: BoolArray
    ) -> tuple[FloatArray, BoolArray, FastState]:
        """Coast/recovery (Algorithm 1 line 3): R1's bound per lane and the next state (``has``:
        :meth:`_continuing`)."""
        p = self.params
        ep_next = c.batch.episode if c.batch.episode is not None else np.empty(c.batch.size, dtype=object)
        found = r1.found
        can_coast = ~found & has & (state.seen_steps >= p.n_confirm) & (state.missing_steps < p.n_hold)
        coll = np.where(found, r1.bound, 1.0)
        gap = state.gap_m
        if np.any(can_coast):
            ci = np.nonzero(can_coast)[0]
            gap = gap.copy()
            gap[ci] = state.gap_m[ci] - c.v[ci] * p.dt_s
            coll[ci] = self.kernels.obstacle_bound(gap[ci], state.v_obs_mps[ci], c.v[ci])
        seen = np.where(
            found, np.where(has & (state.missing_steps == 0), state.seen_steps + 1, 1), state.seen_steps
        )
        keep = found | can_coast
        nxt = FastState(
            keep,
            np.where(found, r1.gap_m, np.where(can_coast, gap, 0.0)),
            np.where(found, r1.v_obs_mps, np.where(can_coast, state.v_obs_mps, 0.0)),
            np.where(keep, seen, 0),
            np.where(found, 0, np.where(can_coast, state.missing_steps + 1, 0)),
            self._next_steps(state, ep_next),
            ep_next,
            np.where(found, r1.velocity_age, np.where(can_coast, state.velocity_age, -1)),
        )
        return coll, can_coast, nxt

    @staticmethod
    def _next_steps(state: FastState, ep_next: ObjArray) -> IntArray:
        """``GuardState.steps`` after this step: reset on a new episode, then + 1."""
        steps = state.steps
        if np.any(steps > 0):
            changed = np.asarray(ep_next != state.episode, dtype=bool) & (steps > 0)
            steps = np.where(changed, 0, steps)
        out: IntArray = steps + 1
        return out

    # -- restrict -----------------------------------------------------------------------------------
    def _restrict(
        self, bt: SceneBatch, rules: LaneRules, coll: FloatArray, coasting: BoolArray
    ) -> BatchDecision:
        """The bound vector (each entry min(1, rule value)) and the clamp projection with binding rules
        (:func:`~nsguard_ref.fast.clamp.clamp_lanes`)."""
        n = bt.size
        values = np.empty((len(BOUND_NAMES), n))
        for j, v in enumerate((coll, rules.speed, rules.red, rules.ped, rules.lat)):
            values[j] = v
        g = np.empty((len(BOUND_NAMES), n))
        x = np.empty((2, n))
        binding = np.empty((n, len(RULE_NAMES)), dtype=bool)
        intervened = np.empty(n, dtype=bool)
        failed = np.empty(n, dtype=bool)
        u0 = np.ascontiguousarray(bt.proposal_u, dtype=np.float64)
        s0 = np.ascontiguousarray(bt.proposal_s, dtype=np.float64)
        clamp_lanes(u0, s0, values, self._fast_rows, g, x, binding, intervened, failed)
        return BatchDecision(x[0], x[1], g[0], g[1], g[2], g[3], g[4], binding, intervened, coasting, failed)
