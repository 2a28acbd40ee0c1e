"""Engines: what computes the reference's answer for a record.

:class:`ReferenceEngine` (the reference guard, the default) and the accelerated fast engine
(:class:`FastReplayer`, the certified fast guard with the reference deciding every fragile
verdict; :class:`FastCandidate` is the fast guard as a one-scene candidate).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Final, Protocol

import numpy as np

from nsguard_ref.commands import FULL_BRAKE
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import NsguardError
from nsguard_ref.guard import Guard, GuardState
from nsguard_ref.oracle.classify import Classifier, Expected, RecordResult, invalid_result
from nsguard_ref.oracle.report import AgreeBlock
from nsguard_ref.params import Params
from nsguard_ref.scene import Command, Scene
from nsguard_ref.trace import (
    RawRecord,
    TraceRecord,
)

ENGINES: Final = ("reference", "fast")
"""Engines :func:`check_trace` can compute the reference's answers with."""


class Engine(Protocol):
    """Computes the reference's :class:`Expected` for one scene and the next guard state."""

    name: str

    def expect(self, scene: Scene, state: GuardState | None) -> tuple[Expected, GuardState]:
        """The reference's answer for one scene, given the guard state before it.

        Parameters
        ----------
        scene
            The recorded scene (with the candidate's proposal).
        state
            The reference guard's state before this step (``None`` at an episode's start).

        Returns
        -------
        tuple of (Expected, GuardState)
            The reference's bounds, g, command x* and binding rules, and the state after the step.
        """
        ...


class ReferenceEngine:
    """The reference guard's rules and exact projection (:class:`~nsguard_ref.guard.Guard`)."""

    name = "reference"

    def __init__(self, guard: Guard) -> None:
        self.guard = guard
        self._rules = tuple(r.rule for r in guard.table.rows)

    def expect(self, scene: Scene, state: GuardState | None) -> tuple[Expected, GuardState]:
        r"""The reference guard's read → reason → restrict for one scene (paper Eq. 9).

        .. math::

            g = \mathcal{R}\big(\mathcal{S}(o)\big) \ \text{(Eq. 4)}, \qquad
            x^\star = \operatorname*{arg\,min}_{x \in C(o)} \tfrac12 \lVert x - x_0 \rVert_2^2
            \ \text{(Eqs. 10, 11)}

        Parameters
        ----------
        scene
            The recorded scene (with the candidate's proposal x0).
        state
            The reference guard's state before this step (``None`` at an episode's start).

        Returns
        -------
        tuple of (Expected, GuardState)
            The reference's bounds, g, exact x* and the rules of its active rows (full brake with
            status ``projection_failed`` if the projection fails), and the next state.
        """
        guard = self.guard
        outputs, next_state = guard.reason(scene, state)
        bounds = guard.bounds(outputs)
        g = tuple(guard.table.g(bounds))
        try:
            cert = guard.restrict(scene.proposal, bounds)
        except NsguardError as exc:  # not expected: full brake is always feasible (proved)
            fb = (Fraction(FULL_BRAKE.u), Fraction(FULL_BRAKE.s))
            return (
                Expected(bounds, g, (FULL_BRAKE.u, FULL_BRAKE.s), fb, (), "projection_failed", str(exc)),
                next_state,
            )
        m = len(self._rules)
        active = tuple(dict.fromkeys(self._rules[i] for i in cert.active if i < m))
        return Expected(bounds, g, cert.x, cert.x_exact, active), next_state


# --------------------------------------------------------------------------------------------
# The accelerated engine: the certified fast guard, the reference wherever a verdict is fragile.

FAST_MARGIN: Final = 1e-11
"""A fast-engine verdict is *fragile* when a quantity it rests on (distance to x*, a bound
difference, a residual of D x - g) lies within this of a decision threshold (tol, 0, the exact
band); such records are re-decided by the reference. It is ten times the agreement to which the
fast guard is certified (1e-12), so a robust verdict is the reference's verdict."""

_TrackTuple = tuple[bool, float, float, int, int, int, Any, int]
"""One episode's R1 memory in the fast guard's terms: has_track, gap, v_obs, seen, missing,
steps, episode, radar age of v_obs (-1: none)."""

_EMPTY_TRACK: Final[_TrackTuple] = (False, 0.0, 0.0, 0, 0, 0, None, -1)


def _fast_module() -> Any:
    try:
        return importlib.import_module("nsguard_ref.fast")
    except ImportError as exc:  # pragma: no cover - the module ships with the package
        raise NsguardError(f"engine fast: nsguard_ref.fast is not available ({exc})") from exc


class FastCandidate:
    """The fast guard (:mod:`nsguard_ref.fast`) as a one-scene-at-a-time candidate.

    ``step(scene_or_dict, state) -> ((command, bounds), state)``, for :func:`crosscheck` and
    :func:`nsguard_ref.vectors.run_vectors`. A scene dict is read with
    :meth:`Scene.from_dict` (so bad input raises :class:`~nsguard_ref.errors.SceneError`).
    """

    def __init__(self, params: Params | str = "paper") -> None:
        fast = _fast_module()
        self.guard = fast.FastGuard(params)
        self._pack = fast.pack

    def step(self, scene: Scene | Mapping[str, Any], state: Any = None) -> tuple[Any, Any]:
        """One fast-guard step on one scene.

        Parameters
        ----------
        scene
            A :class:`Scene` or its JSON dict (read with :meth:`Scene.from_dict`).
        state
            The fast guard's state from the previous step (``None`` at the start).

        Returns
        -------
        tuple
            ``((command, bounds), next_state)``: the executed :class:`Command`, the bound of each
            entry of g by name, and the fast guard's next state.
        """
        sc = scene if isinstance(scene, Scene) else Scene.from_dict(scene)
        d, nxt = self.guard.step_batch(self._pack([sc]), state)
        bounds = {b: float(getattr(d, b)[0]) for b in BOUND_NAMES}
        return (Command(float(d.u[0]), float(d.s[0])), bounds), nxt


@dataclass(slots=True)
class _FastEpisode:
    last_step: int
    last_line: int
    track: _TrackTuple
    window_start: int


class FastReplayer:
    """Check records with the fast guard in batches; the reference decides every fragile verdict.

    Records are buffered (``batch`` at a time), grouped by episode in file order and stepped with
    :meth:`nsguard_ref.fast.FastGuard.run_episode` (few long episodes) or
    :meth:`~nsguard_ref.fast.FastGuard.step_batch` over "waves" of one record per episode (many
    interleaved episodes). Each verdict is then classified as by the reference path. An
    episode's stretch in the batch is re-run with the reference guard (from the same R1 memory)
    when the fast guard reports a failed projection, or when any of its verdicts is fragile (see
    :data:`FAST_MARGIN`); so every exact boundary decision uses the reference's g. Every
    ``audit_every`` records, one record is also computed by the reference and compared: a
    difference above 1e-12 stops the check with :class:`~nsguard_ref.errors.NsguardError`.

    Worst-case replay windows: the R1 memory before a record is known to be empty when the record
    starts an episode or a batch stretch with no memory, or (waves) after every step; otherwise the
    window reaches back to the last such point, which is always a correct (if longer) replay.
    """

    name = "fast"

    def __init__(
        self, params: Params, classifier: Classifier, *, batch: int = 8192, audit_every: int = 256
    ) -> None:
        fast = _fast_module()
        self._fast = fast.FastGuard(params)
        self._columnar = importlib.import_module("nsguard_ref.columnar")
        self._FastState = fast.FastState
        self.reference = ReferenceEngine(Guard(params=params))
        self.classifier = classifier
        self.batch = batch
        self.audit_every = audit_every
        self._since_audit = audit_every  # audit the first stretch
        self._buffer: list[tuple[int, RawRecord]] = []
        self._episodes: dict[str, _FastEpisode] = {}
        self.stats = {"fast": 0, "reference": 0, "audited": 0}

    @property
    def episodes(self) -> int:
        """Number of distinct episodes seen so far."""
        return len(self._episodes)

    def feed(self, line: int, raw: RawRecord) -> list[RecordResult | AgreeBlock]:
        """Buffer one raw record; check the buffer once it holds ``batch`` records.

        Parameters
        ----------
        line
            The record's 1-based line (or row) number in the trace.
        raw
            The record as read from the trace, not yet decoded.

        Returns
        -------
        list of RecordResult or AgreeBlock
            The verdicts of the checked batch (empty while the record is only buffered).
        """
        self._buffer.append((line, raw))
        if len(self._buffer) >= self.batch:
            return self.flush()
        return []

    def flush(self) -> list[RecordResult | AgreeBlock]:
        """Check every buffered record now and return the verdicts (empty if none is buffered)."""
        items, self._buffer = self._buffer, []
        return self.feed_columns(self._columnar.decode_lines(items)) if items else []

    def feed_columns(self, cols: Any) -> list[RecordResult | AgreeBlock]:
        """Check a chunk already read as :class:`nsguard_ref.columnar.Columns` (after any buffered
        records: call :meth:`flush` first)."""
        self.stats["fallback_decoded"] = self.stats.get("fallback_decoded", 0) + cols.fallback
        return self._process(cols)

    # -- state conversions ------------------------------------------------------------------------
    def _guard_state(self, t: _TrackTuple) -> GuardState:
        from nsguard_ref.rules import Track

        has, gap, vo, seen, missing, steps, episode, age = t
        what = "obstacle (from the fast guard's state)"
        rules = {"R1": Track(gap, vo, what, seen, missing, None if age < 0 else age)} if has else {}
        return GuardState(rules, steps, episode)

    def _track_of(self, state: GuardState) -> _TrackTuple:
        fs = self._FastState.from_guard_states([state])
        return self._lane(fs, 0)

    @staticmethod
    def _lane(fs: Any, i: int) -> _TrackTuple:
        return (
            bool(fs.has_track[i]),
            float(fs.gap_m[i]),
            float(fs.v_obs_mps[i]),
            int(fs.seen_steps[i]),
            int(fs.missing_steps[i]),
            int(fs.steps[i]),
            fs.episode[i],
            int(fs.velocity_age[i]),
        )

    def _state_of(self, tracks: Sequence[_TrackTuple]) -> Any:
        cols = list(zip(*tracks, strict=True)) if tracks else [()] * 8
        episode = np.empty(len(tracks), dtype=object)
        episode[:] = list(cols[6])
        return self._FastState(
            np.array(cols[0], dtype=bool),
            np.array(cols[1], dtype=np.float64),
            np.array(cols[2], dtype=np.float64),
            np.array(cols[3], dtype=np.int64),
            np.array(cols[4], dtype=np.int64),
            np.array(cols[5], dtype=np.int64),
            episode,
            np.array(cols[7], dtype=np.int64),
        )

    # -- one batch --------------------------------------------------------------------------------
    def _process(self, cols: Any) -> list[RecordResult | AgreeBlock]:
        results: list[RecordResult | AgreeBlock] = [invalid_result(line, err) for line, err in cols.errors]
        groups: dict[str, list[tuple[int, int, int]]] = {}
        last: dict[str, tuple[int, int]] = {}
        for i, (line, ep, step) in enumerate(zip(cols.lines, cols.episode, cols.step, strict=True)):
            prev = last.get(ep)
            if prev is None and ep in self._episodes:
                prev = (self._episodes[ep].last_step, self._episodes[ep].last_line)
            if prev is not None and step <= prev[0]:
                reason = (
                    f"step {step} does not follow step {prev[0]} of episode {ep!r} "
                    f"(line {prev[1]}); steps must increase within an episode"
                )
                results.append(RecordResult(line, "invalid", ep, step, reason=reason, field="scene.step"))
                continue
            gap = 0 if prev is None else step - prev[0] - 1
            last[ep] = (step, line)
            groups.setdefault(ep, []).append((line, i, gap))
        if not groups:
            return results
        start = {ep: (self._episodes[ep].track if ep in self._episodes else _EMPTY_TRACK) for ep in groups}
        dec, empty_before, end = self._run_fast(cols.batch, groups, start)
        has_bounds = (~np.isnan(cols.bounds)).any(axis=1)
        ctx = _Chunk(cols, cols.out_u.tolist(), cols.out_s.tolist(), has_bounds.tolist(), has_bounds)
        for ep, recs in groups.items():
            results.extend(self._classify_group(ctx, ep, recs, start[ep], dec[ep], empty_before, end[ep]))
        return results

    def _run_fast(
        self, batch: Any, groups: dict[str, list[tuple[int, int, int]]], start: dict[str, _TrackTuple]
    ) -> tuple[dict[str, np.ndarray], dict[int, bool], dict[str, _TrackTuple]]:
        """The fast guard's answers per episode, one row per record: u, s, the five bounds and
        whether the projection failed (1.0); which records start from an empty R1 memory; and
        each episode's memory after its last record."""
        dec: dict[str, np.ndarray] = {}
        empty_before: dict[int, bool] = {}
        cur = dict(start)
        longest = max(len(g) for g in groups.values())
        if longest <= len(groups):  # many short stretches: one step_batch per wave
            for ep, g in groups.items():
                dec[ep] = np.empty((len(g), 3 + len(BOUND_NAMES)))
            for k in range(longest):
                eps = [ep for ep, g in groups.items() if len(g) > k]
                recs = [groups[ep][k] for ep in eps]
                d, nxt = self._fast.step_batch(
                    batch.take(np.array([i for _, i, _ in recs], dtype=np.int64)),
                    self._state_of([cur[ep] for ep in eps]),
                )
                out = self._answers(d)
                for lane, (ep, (line, _, _)) in enumerate(zip(eps, recs, strict=True)):
                    empty_before[line] = not cur[ep][0]
                    dec[ep][k] = out[lane]
                    cur[ep] = self._lane(nxt, lane)
        else:  # few long stretches: one run_episode each
            for ep, g in groups.items():
                idx = np.array([i for _, i, _ in g], dtype=np.int64)
                sel = slice(int(idx[0]), int(idx[-1]) + 1) if _contiguous(idx) else idx
                sub = batch.take(sel)
                d, nxt = self._fast.run_episode(sub, self._state_of([cur[ep]]))
                dec[ep] = self._answers(d)
                empty_before[g[0][0]] = not cur[ep][0]
                cur[ep] = self._lane(nxt, 0)
        return dec, empty_before, cur

    @staticmethod
    def _answers(d: Any) -> np.ndarray:
        cols = [d.u, d.s, *(getattr(d, b) for b in BOUND_NAMES), d.projection_failed]
        return np.stack([np.asarray(c, dtype=np.float64) for c in cols], axis=1)

    @staticmethod
    def _columns(d: Any) -> list[list[Any]]:
        return [
            d.u.tolist(),
            d.s.tolist(),
            *(getattr(d, b).tolist() for b in BOUND_NAMES),
            d.projection_failed.tolist(),
        ]

    def _expected(self, lane: tuple[Any, ...]) -> Expected:
        u, s = lane[0], lane[1]
        bounds = dict(zip(BOUND_NAMES, lane[2 : 2 + len(BOUND_NAMES)], strict=True))
        g = tuple(self.classifier.table.g(bounds))
        return Expected(bounds, g, (u, s), (Fraction(u), Fraction(s)))

    def _classify_group(
        self,
        ctx: _Chunk,
        ep: str,
        recs: list[tuple[int, int, int]],
        start: _TrackTuple,
        dec: np.ndarray,
        empty_before: dict[int, bool],
        end: _TrackTuple,
    ) -> list[RecordResult | AgreeBlock]:
        known = self._episodes.get(ep)
        window = known.window_start if known is not None else recs[0][0]
        out: list[RecordResult | AgreeBlock] = []
        fragile = False
        audit = self._since_audit >= self.audit_every
        cols = ctx.cols
        quick, outside = self._robust_agree(ctx, recs, dec)
        if audit:
            quick[0] = False  # the audited record goes the full way
        n_quick = outside_c = gaps = 0
        for k, (line, i, gap) in enumerate(recs):
            if empty_before.get(line, False):
                window = line
            if quick[k]:
                n_quick += 1
                outside_c += bool(outside[k])
                gaps += gap != 0
                continue
            lane = dec[k].tolist()
            if lane[-1]:  # the fast guard's projection failed: the reference decides
                fragile = True
                break
            expected = self._expected(lane)
            if audit and k == 0:
                self._audit(line, cols.record(i), start, expected)
            bounds = cols.bounds_of(i) if ctx.has_bounds[i] else None
            r = self.classifier.classify_values(
                line,
                ep,
                cols.step[i],
                ctx.u[i],
                ctx.s[i],
                bounds,
                expected,
                replay_from=window,
                gap_steps=gap,
            )
            if self.classifier.fragile(r, bounds, expected, FAST_MARGIN):
                fragile = True
                break
            out.append(r)
        self._since_audit = 0 if audit else self._since_audit + len(recs)
        if fragile:
            return list(self._reference_group(cols, ep, recs, start))
        if n_quick:
            out.append(AgreeBlock(n_quick, outside_c, gaps))
        self.stats["fast"] += len(recs)
        self._episodes[ep] = _FastEpisode(cols.step[recs[-1][1]], recs[-1][0], end, window)
        return out

    def _robust_agree(
        self, ctx: _Chunk, recs: list[tuple[int, int, int]], dec: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Which records are robustly ``agree`` (no reported bounds, the projection found, the
        command within ``tol - FAST_MARGIN`` of x*: :meth:`Classifier.fragile` is then false),
        and for each whether the command lies outside C (``violation > 0``). The classifier's
        arithmetic, elementwise: the same floats."""
        idx = np.fromiter((i for _, i, _ in recs), dtype=np.int64, count=len(recs))
        u, s = ctx.cols.out_u[idx], ctx.cols.out_s[idx]
        distance = np.maximum(np.abs(u - dec[:, 0]), np.abs(s - dec[:, 1]))
        quick = (distance < self.classifier.tol - FAST_MARGIN) & (dec[:, -1] == 0.0)
        quick &= ~ctx.has_bounds_array[idx]
        top = np.full(len(recs), -math.inf)
        col = {b: dec[:, 2 + j] for j, b in enumerate(BOUND_NAMES)}
        for (d0, d1), (terms, const) in zip(self.classifier._D, self.classifier.table.rhs, strict=True):
            total: Any = 0
            for b, c in terms:
                total = total + c * col[b]
            g = const + total
            top = np.maximum(top, d0 * u + d1 * s - g)
        return quick, top > 0.0

    def _audit(self, line: int, rec: TraceRecord, start: _TrackTuple, fast: Expected) -> None:
        self.stats["audited"] += 1
        ref, _ = self.reference.expect(rec.scene, self._guard_state(start))
        worst = max(
            [abs(fast.bounds[b] - ref.bounds[b]) for b in BOUND_NAMES]
            + [abs(fast.x[0] - ref.x[0]), abs(fast.x[1] - ref.x[1])]
        )
        if not worst <= 1e-12:
            raise NsguardError(
                f"engine fast: the fast guard disagrees with the reference at line {line} by {worst:.3g} "
                f"(fast bounds {dict(fast.bounds)}, reference {dict(ref.bounds)}); "
                "rerun with --engine reference"
            )

    def _reference_group(
        self, cols: Any, ep: str, recs: list[tuple[int, int, int]], start: _TrackTuple
    ) -> list[RecordResult]:
        known = self._episodes.get(ep)
        window = known.window_start if known is not None else recs[0][0]
        state = self._guard_state(start)
        out: list[RecordResult] = []
        last_step = 0
        for line, i, gap in recs:
            rec = cols.record(i)
            if not state.rules:
                window = line
            expected, state = self.reference.expect(rec.scene, state)
            out.append(
                self.classifier.classify(
                    line, rec.scene, rec.output, rec.bounds, expected, replay_from=window, gap_steps=gap
                )
            )
            last_step = rec.step
        self.stats["reference"] += len(recs)
        self._episodes[ep] = _FastEpisode(last_step, recs[-1][0], self._track_of(state), window)
        return out


@dataclass(frozen=True, slots=True)
class _Chunk:
    """One chunk's columns with the per-record values the classifier reads, as Python lists."""

    cols: Any
    u: list[float]
    s: list[float]
    has_bounds: list[bool]
    has_bounds_array: np.ndarray


def _contiguous(idx: Any) -> bool:
    return bool(len(idx) and int(idx[-1]) - int(idx[0]) + 1 == len(idx))
