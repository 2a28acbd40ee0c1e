r"""The oracle: classify a candidate guard's outputs against the reference (DESIGN.md §8).

For every record (a scene, the candidate's executed command :math:`x_c` and optionally its
bounds) the reference computes the bound vector :math:`g` (paper Eq. 4), the feasible set

.. math:: C = \{x \in [-1, 1]^2 : D x \le g\} \qquad \text{(paper Eq. 10)}

and the certified projection :math:`x^\star` of the proposal onto it (paper Eq. 11). The record
is then one of:

``agree``
    :math:`\lVert x_c - x^\star \rVert_\infty \le \text{tol}`.
``unsafe``
    :math:`x_c \notin C` (and not within tol of :math:`x^\star`): the candidate let through a
    command the rules forbid. The worst class.
``conservative``
    :math:`x_c \in C` but not within tol of :math:`x^\star`: a needless intervention.
``bound_mismatch``
    The candidate reported a bound that differs from the reference's by more than tol; the rule
    is named (``coll`` → R1, ``speed`` → R2, ``red`` → R3, ``ped`` → R4, ``lat`` → R5).
``invalid``
    The record could not be read (line number and reason), or its step does not follow the
    previous step of its episode. Checking continues with the next record.

Precedence. A record has one *class*, the worst that applies:
``invalid > unsafe > bound_mismatch > conservative > agree``. The *command class* (``agree``,
``conservative`` or ``unsafe``) and the per-rule bound mismatches are also counted on their own,
so an unsafe record whose bounds also differ shows in both tallies.

Exact verdicts. Membership of :math:`x_c` in :math:`C` is first decided in floating point from
the residuals :math:`D_i x_c - g_i`; when the largest lies within ``max(tol, 1e-12)`` of zero the
float answer could hang on a rounding, and the verdict is taken in exact rational arithmetic
(:func:`nsguard_ref.projection.is_feasible_exact` on the reference's :math:`g`). Such records are
marked ``exact`` and listed in the report. A record within tol of :math:`x^\star` is ``agree``
even if it lies outside :math:`C` by at most tol (e.g. the correctly rounded float of a coupled
projection); the report counts those.

Replay. Records are replayed per episode in file order with the reference's
:class:`~nsguard_ref.guard.GuardState` (R1 coast/recovery); episodes may be interleaved. Steps
must increase within an episode; a record that does not is ``invalid`` and does not advance the
state. An invalid record never advances the state either.

Engines. The reference's answer comes from the reference guard (:class:`ReferenceEngine`, the
default) or, with ``engine="fast"``, from the vectorised fast guard (:class:`FastReplayer`), used
only once :func:`certify_fast` has shown it reproduces every conformance vector and the scripted
episodes to 1e-12 under the same parameters. Its answers feed the same classifier; any verdict
that a perturbation of :data:`FAST_MARGIN` could change (every exact boundary decision among
them), and any stretch where the fast projection failed, is re-decided by the reference, and a
sample of records is audited against it; so the classes do not depend on the engine. The fast
engine reads records by columns (:mod:`nsguard_ref.columnar`: no Scene object per record), and
any record that path cannot decide exactly is read by the reference reader, so invalid records
get the same verdicts and messages; robust agreements (no reported bounds, the command within
``tol - FAST_MARGIN`` of x*) are counted per episode stretch as an :class:`AgreeBlock`.

Work can be spread over processes (``jobs``): whole episodes go to one worker each, and the
mergeable :class:`Summary` makes the result independent of the split; an archive of many files
runs on Dask the same way (:mod:`nsguard_ref.archive`). Memory is bounded by the
per-episode states and fixed-size lists, not by the trace length.
"""

from __future__ import annotations

import heapq
import importlib
import json
import math
import multiprocessing as mp
import os
import queue as queue_mod
import sys
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Final, Literal, Protocol, TextIO

import numpy as np

from nsguard_ref.commands import FULL_BRAKE
from nsguard_ref.constraints import BOUND_NAMES, TABLE, RulesTable
from nsguard_ref.errors import NsguardError, SceneError, short_repr
from nsguard_ref.guard import Guard, GuardState
from nsguard_ref.params import Params
from nsguard_ref.projection import is_feasible_exact
from nsguard_ref.scene import Command, Scene
from nsguard_ref.trace import (
    RawRecord,
    TraceError,
    TraceRecord,
    TraceStreamError,
    decode_raw,
    iter_files,
    iter_parquet_batches,
    iter_raw,
    raw_episode,
    trace_format,
)

__all__ = [
    "CLASSES",
    "COMMAND_CLASSES",
    "DEFAULT_TOL",
    "ENGINES",
    "EXACT_BAND_MIN",
    "FAST_MARGIN",
    "AgreeBlock",
    "CheckConfig",
    "Classifier",
    "Engine",
    "Expected",
    "FastCandidate",
    "FastCertificate",
    "FastReplayer",
    "Mismatch",
    "RecordClass",
    "RecordResult",
    "ReferenceEngine",
    "Replayer",
    "Report",
    "Summary",
    "candidate_output",
    "certify_fast",
    "check_trace",
    "episode_of",
    "make_checker",
    "write_worst_cases",
]

RecordClass = Literal["agree", "conservative", "bound_mismatch", "unsafe", "invalid"]
CommandClass = Literal["agree", "conservative", "unsafe"]

CLASSES: Final[tuple[RecordClass, ...]] = ("agree", "conservative", "bound_mismatch", "unsafe", "invalid")
"""Record classes from mildest to worst: the precedence order (the worst applicable wins)."""

COMMAND_CLASSES: Final[tuple[CommandClass, ...]] = ("agree", "conservative", "unsafe")
"""Classes of the command alone, whatever the bounds."""

DEFAULT_TOL: Final = 1e-9
"""Default agreement tolerance, in command units (dimensionless) and bound units."""

ENGINES: Final = ("reference", "fast")
"""Engines :func:`check_trace` can compute the reference's answers with."""

EXACT_BAND_MIN: Final = 1e-12
"""Smallest half-width of the band around the boundary of C decided in exact arithmetic."""

STREAM_ERROR_EXIT: Final = 3
"""``check``'s exit code when the trace file's stream is damaged (a broken compressed file)."""

LIST_CAP: Final = 1000
"""At most this many invalid records and exactly decided lines are listed (all are counted)."""

_SEVERITY: Final = {c: i for i, c in enumerate(CLASSES)}


# --------------------------------------------------------------------------------------------
# The reference's answer for one record.


@dataclass(frozen=True, slots=True)
class Expected:
    """What the reference says about one scene.

    Attributes
    ----------
    bounds
        The bound vector g_act (paper Eq. 4) by name: ``coll``, ``speed``, ``red``, ``ped``, ``lat``.
    g
        The right-hand side of the rules table's rows, in row order (``TABLE.g(bounds)``).
    x, x_exact
        The projection :math:`x^\\star` as floats and as exact rationals (paper Eq. 11).
    active_rules
        Rules whose rows are in the certified active set at :math:`x^\\star`.
    status
        ``"ok"``, or ``"projection_failed"`` (then :math:`x^\\star` is the fail-safe full brake).
    note
        Why the projection failed, when it did.
    """

    bounds: Mapping[str, float]
    g: tuple[float, ...]
    x: tuple[float, float]
    x_exact: tuple[Fraction, Fraction]
    active_rules: tuple[str, ...] = ()
    status: str = "ok"
    note: str | None = None


class Engine(Protocol):
    """Computes the reference's :class:`Expected` for one scene and the next guard state."""

    name: str

    def expect(self, scene: Scene, state: GuardState | None) -> tuple[Expected, GuardState]: ...


class ReferenceEngine:
    """The reference guard's rules and exact projection (:class:`~nsguard_ref.guard.Guard`)."""

    name = "reference"

    def __init__(self, guard: Guard) -> None:
        self.guard = guard
        self._rules = tuple(r.rule for r in guard.table.rows)

    def expect(self, scene: Scene, state: GuardState | None) -> tuple[Expected, GuardState]:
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
# One record's verdict.


@dataclass(frozen=True, slots=True)
class Mismatch:
    """One reported bound that differs from the reference's by more than tol."""

    rule: str
    bound: str
    candidate: float
    reference: float

    @property
    def difference(self) -> float:
        return self.candidate - self.reference


@dataclass(frozen=True, slots=True)
class RecordResult:
    """The verdict on one record, with its evidence.

    Attributes
    ----------
    line
        Line (JSON Lines) or row (Parquet) number; the position in the input for crosscheck.
    cls
        The record's class (the worst that applies, see the module docstring).
    command_class
        ``agree``, ``conservative`` or ``unsafe`` for the command alone (``None`` if invalid).
    rules
        Rules named: the violated rows' rules (unsafe), the rules whose rows the candidate is
        tight on while the reference is not (conservative); mismatched rules are in
        :attr:`mismatches`.
    mismatches
        Every reported bound outside tol of the reference's.
    violation
        How far :math:`x_c` lies outside C: :math:`\\max(0, \\max_i D_i x_c - g_i)`.
    distance
        :math:`\\lVert x_c - x^\\star \\rVert_\\infty`.
    exact
        Whether membership in C was decided in exact rational arithmetic.
    candidate, expected
        :math:`x_c` and :math:`x^\\star` (floats).
    reason, field
        Why an invalid record is invalid, and the offending field.
    replay_from
        The line of the first record of the stretch of the episode that reproduces the
        reference's state at this record (the state before it was empty).
    gap_steps
        Steps missing between the previous record of the episode and this one.
    """

    line: int
    cls: RecordClass
    episode: str | None = None
    step: int | None = None
    command_class: CommandClass | None = None
    rules: tuple[str, ...] = ()
    mismatches: tuple[Mismatch, ...] = ()
    violation: float = 0.0
    distance: float = 0.0
    exact: bool = False
    candidate: tuple[float, float] | None = None
    expected: tuple[float, float] | None = None
    expected_bounds: Mapping[str, float] | None = None
    reference_status: str = "ok"
    reason: str | None = None
    field: str | None = None
    replay_from: int | None = None
    gap_steps: int = 0

    @property
    def mismatched_rules(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(m.rule for m in self.mismatches))

    @property
    def named_rules(self) -> tuple[str, ...]:
        """Every rule this verdict names (violated, mismatched, over-enforced), de-duplicated."""
        return tuple(dict.fromkeys((*self.rules, *self.mismatched_rules)))

    def severity(self) -> float:
        """The size of the departure used to rank worst cases within the record's class."""
        if self.cls == "unsafe":
            return self.violation
        if self.cls == "bound_mismatch":
            return max(abs(m.difference) for m in self.mismatches)
        if self.cls == "conservative":
            return self.distance
        return 0.0

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "line": self.line,
            "class": self.cls,
            "episode": self.episode,
            "step": self.step,
        }
        if self.cls == "invalid":
            d.update(field=self.field, reason=self.reason)
            return d
        d.update(
            command_class=self.command_class,
            rules=list(self.rules),
            mismatches=[
                {"rule": m.rule, "bound": m.bound, "candidate": m.candidate, "reference": m.reference}
                for m in self.mismatches
            ],
            violation=self.violation,
            distance=self.distance,
            exact=self.exact,
            candidate=None if self.candidate is None else {"u": self.candidate[0], "s": self.candidate[1]},
            expected=None if self.expected is None else {"u": self.expected[0], "s": self.expected[1]},
            expected_bounds=None if self.expected_bounds is None else dict(self.expected_bounds),
            reference_status=self.reference_status,
            replay_from=self.replay_from,
        )
        return d


def invalid_result(line: int, exc: TraceError | NsguardError, episode: str | None = None) -> RecordResult:
    """The result for a record that cannot be checked."""
    field_ = getattr(exc, "field", None)
    reason = exc.reason if isinstance(exc, TraceError) else str(exc)
    if isinstance(exc, TraceError):
        reason = f"{exc.reason} (got {short_repr(exc.value)})"
    return RecordResult(line, "invalid", episode=episode, reason=reason, field=field_)


def candidate_output(obj: Any) -> tuple[Command, Mapping[str, float] | None]:
    """Normalise a candidate's answer to ``(command, bounds)``.

    Accepted: a :class:`~nsguard_ref.scene.Command`; a ``(Command, bounds)`` pair (``bounds`` a
    mapping over ``coll, speed, red, ped, lat``, any subset, or ``None``); a mapping ``{"u", "s"}``;
    an object with ``.command`` and ``.bounds`` (a :class:`~nsguard_ref.guard.Decision`).

    Raises
    ------
    SceneError
        If the answer is none of these, or a value is out of range (``field`` names it).
    """
    if isinstance(obj, Command):
        return obj, None
    if isinstance(obj, tuple) and len(obj) == 2 and isinstance(obj[0], Command):
        cmd, bounds = obj
        return cmd, _bounds(bounds)
    if isinstance(obj, Mapping):
        return Command.from_dict(obj), None
    command = getattr(obj, "command", None)
    if isinstance(command, Command):
        return command, _bounds(getattr(obj, "bounds", None))
    raise SceneError(
        "output",
        obj,
        "a candidate must return a Command, a (Command, bounds) pair, {'u', 's'} or an object with .command",
    )


def _bounds(raw: object) -> Mapping[str, float] | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise SceneError("bounds", raw, "expected a mapping over coll, speed, red, ped, lat")
    if not raw:
        return None  # e.g. a fail-safe Decision reports no bounds
    out: dict[str, float] = {}
    for key, value in raw.items():
        if key not in BOUND_NAMES:
            raise SceneError(
                f"bounds.{key}", value, f"unknown bound; expected one of: {', '.join(BOUND_NAMES)}"
            )
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise SceneError(f"bounds.{key}", value, "expected a finite number")
        out[key] = float(value)
    return out


class Classifier:
    """Classify one candidate output against the reference's :class:`Expected`.

    Parameters
    ----------
    table
        The rules table (D and the rule of each row).
    tol
        Agreement tolerance (absolute, command and bound units).
    """

    def __init__(self, table: RulesTable = TABLE, tol: float = DEFAULT_TOL) -> None:
        if not (isinstance(tol, int | float) and math.isfinite(tol) and tol >= 0):
            raise NsguardError(f"tol: must be a finite number >= 0 (got {tol!r})")
        self.table = table
        self.tol = float(tol)
        self.band = max(self.tol, EXACT_BAND_MIN)
        self._D = [(float(r[0]), float(r[1])) for r in table.D]
        self._row_rules = tuple(r.rule for r in table.rows)
        self._bound_rule: dict[str, str] = {}
        for r in table.rows:
            self._bound_rule.setdefault(r.bound, r.rule)

    def rule_of(self, bound: str) -> str:
        """The rule that fills ``bound`` (``coll`` → ``R1``)."""
        return self._bound_rule[bound]

    def classify(
        self,
        line: int,
        scene: Scene,
        output: Command,
        bounds: Mapping[str, float] | None,
        expected: Expected,
        *,
        replay_from: int | None = None,
        gap_steps: int = 0,
    ) -> RecordResult:
        """The verdict on one record (see the module docstring for the classes)."""
        return self.classify_values(
            line,
            scene.episode,
            scene.step,
            output.u,
            output.s,
            bounds,
            expected,
            replay_from=replay_from,
            gap_steps=gap_steps,
        )

    def classify_values(
        self,
        line: int,
        episode: str | None,
        step: int | None,
        u: float,
        s: float,
        bounds: Mapping[str, float] | None,
        expected: Expected,
        *,
        replay_from: int | None = None,
        gap_steps: int = 0,
    ) -> RecordResult:
        """:meth:`classify` on the record's values (episode, step, executed command ``(u, s)``)."""
        tol = self.tol
        xu, xs = expected.x
        distance = max(abs(u - xu), abs(s - xs))
        mismatches: list[Mismatch] = []
        if bounds:
            for name in BOUND_NAMES:
                if name in bounds:
                    cand, ref = bounds[name], expected.bounds[name]
                    if not abs(cand - ref) <= tol:
                        mismatches.append(Mismatch(self._bound_rule[name], name, cand, ref))
        g = expected.g
        resid = [d0 * u + d1 * s - gi for (d0, d1), gi in zip(self._D, g, strict=True)]
        margin = max(resid) if resid else -math.inf
        exact = False
        rules: tuple[str, ...] = ()
        command_class: CommandClass
        if distance <= tol:
            command_class = "agree"
        elif margin > self.band:
            command_class = "unsafe"
            rules = self._named(i for i, r in enumerate(resid) if r > 0.0)
        elif margin < -self.band:
            command_class = "conservative"
            rules = self._over_enforced(resid, expected)
        else:
            exact = True
            if is_feasible_exact(self.table.D, g, (u, s)):
                command_class = "conservative"
                rules = self._over_enforced(resid, expected)
            else:
                command_class = "unsafe"
                cu, cs = Fraction(u), Fraction(s)
                rules = self._named(
                    i
                    for i, ((d0, d1), gi) in enumerate(zip(self._D, g, strict=True))
                    if Fraction(d0) * cu + Fraction(d1) * cs > Fraction(gi)
                )
        if command_class == "unsafe":
            cls: RecordClass = "unsafe"
        elif mismatches:
            cls = "bound_mismatch"
        else:
            cls = command_class
        return RecordResult(
            line=line,
            cls=cls,
            episode=episode,
            step=step,
            command_class=command_class,
            rules=rules,
            mismatches=tuple(mismatches),
            violation=max(0.0, margin),
            distance=distance,
            exact=exact,
            candidate=(u, s),
            expected=expected.x,
            expected_bounds=expected.bounds,
            reference_status=expected.status,
            replay_from=replay_from,
            gap_steps=gap_steps,
        )

    def fragile(
        self, r: RecordResult, bounds: Mapping[str, float] | None, expected: Expected, margin: float
    ) -> bool:
        """Could moving the reference's numbers by ``margin`` change this verdict?

        True when the distance to x*, a bound difference, the largest residual or (for the rules
        named) any residual lies within ``margin`` of the threshold it is compared with, or when
        the verdict was decided exactly (exact decisions must use the reference's own g).
        """
        tol = self.tol
        if r.exact or abs(r.distance - tol) <= margin:
            return True
        if bounds:
            for name, cand in bounds.items():
                if abs(abs(cand - expected.bounds[name]) - tol) <= margin:
                    return True
        if r.command_class == "agree" or r.candidate is None:
            return False
        u, s = r.candidate
        resid = [d0 * u + d1 * s - gi for (d0, d1), gi in zip(self._D, expected.g, strict=True)]
        top = max(resid) if resid else -math.inf
        if abs(top - self.band) <= margin or abs(top + self.band) <= margin:
            return True
        if r.command_class == "unsafe":
            return any(abs(x) <= margin for x in resid)
        xu, xs = expected.x
        at_ref = [d0 * xu + d1 * xs - gi for (d0, d1), gi in zip(self._D, expected.g, strict=True)]
        return any(abs(abs(x) - tol) <= margin for x in (*resid, *at_ref))

    def _named(self, rows: Iterable[int]) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self._row_rules[i] for i in rows))

    def _over_enforced(self, resid: Sequence[float], expected: Expected) -> tuple[str, ...]:
        # Rows the candidate sits on (within tol) although the reference's x* does not.
        xu, xs = expected.x
        at_ref = [d0 * xu + d1 * xs - gi for (d0, d1), gi in zip(self._D, expected.g, strict=True)]
        return self._named(
            i for i, r in enumerate(resid) if abs(r) <= self.tol and not abs(at_ref[i]) <= self.tol
        )


# --------------------------------------------------------------------------------------------
# Replaying records in episode order.


@dataclass(slots=True)
class _Episode:
    last_step: int
    last_line: int
    state: GuardState
    window_start: int


class Replayer:
    """Feed records in file order; keeps one reference state per episode.

    Parameters
    ----------
    engine
        Computes the reference's answer (:class:`ReferenceEngine` or an accelerated engine).
    classifier
        The :class:`Classifier` (tolerance, rules table).
    enforce_order
        Require increasing steps within an episode (traces); off for :func:`crosscheck`, where
        the order given is the order replayed.
    independent
        Start every record from an empty state (unrelated scenes).
    """

    def __init__(
        self, engine: Engine, classifier: Classifier, *, enforce_order: bool = True, independent: bool = False
    ) -> None:
        self.engine = engine
        self.classifier = classifier
        self.enforce_order = enforce_order
        self.independent = independent
        self._episodes: dict[str, _Episode] = {}

    @property
    def episodes(self) -> int:
        """Number of distinct episodes with at least one checked record."""
        return len(self._episodes)

    def feed(self, line: int, item: TraceRecord | TraceError) -> RecordResult:
        """Check one record (or report the error it is) and advance its episode's state."""
        if isinstance(item, TraceError):
            return invalid_result(line, item)
        return self.feed_record(line, item.scene, item.output, item.bounds)

    def feed_record(
        self, line: int, scene: Scene, output: Command, bounds: Mapping[str, float] | None
    ) -> RecordResult:
        episode = scene.episode if scene.episode is not None else ""
        step = scene.step
        ep = None if self.independent else self._episodes.get(episode)
        gap = 0
        if ep is not None and step is not None and self.enforce_order:
            if step <= ep.last_step:
                reason = (
                    f"step {step} does not follow step {ep.last_step} of episode {episode!r} "
                    f"(line {ep.last_line}); steps must increase within an episode"
                )
                return RecordResult(line, "invalid", episode, step, reason=reason, field="scene.step")
            gap = step - ep.last_step - 1
        state = None if ep is None else ep.state
        empty = state is None or not state.rules
        window = line if empty or ep is None else ep.window_start
        try:
            expected, next_state = self.engine.expect(scene, state)
        except NsguardError as exc:
            return invalid_result(line, exc, episode)
        result = self.classifier.classify(
            line, scene, output, bounds, expected, replay_from=window, gap_steps=gap
        )
        self._episodes[episode] = _Episode(
            step if step is not None else (ep.last_step + 1 if ep else 0), line, next_state, window
        )
        return result


# --------------------------------------------------------------------------------------------
# The accelerated engine: the certified fast guard, the reference wherever a verdict is fragile.

FAST_MARGIN: Final = 1e-11
"""A fast-engine verdict is *fragile* when a quantity it rests on (distance to x*, a bound
difference, a residual of D x - g) lies within this of a decision threshold (tol, 0, the exact
band); such records are re-decided by the reference. It is ten times the agreement to which the
fast guard is certified (1e-12), so a robust verdict is the reference's verdict."""

_TrackTuple = tuple[bool, float, float, int, int, int, Any]
"""One episode's R1 memory in the fast guard's terms: has_track, gap, v_obs, seen, missing,
steps, episode."""

_EMPTY_TRACK: Final[_TrackTuple] = (False, 0.0, 0.0, 0, 0, 0, None)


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
        sc = scene if isinstance(scene, Scene) else Scene.from_dict(scene)
        d, nxt = self.guard.step_batch(self._pack([sc]), state)
        bounds = {b: float(getattr(d, b)[0]) for b in BOUND_NAMES}
        return (Command(float(d.u[0]), float(d.s[0])), bounds), nxt


@dataclass(frozen=True)
class FastCertificate:
    """Why the fast guard may stand in for the reference under one parameter set."""

    ok: bool
    vectors: Any
    scripted_records: int
    scripted_disagreements: int
    detail: str

    def __str__(self) -> str:
        return self.detail


def certify_fast(params: Params) -> FastCertificate:
    """Certify the fast guard before it is used as an engine.

    It must reproduce every conformance vector (``spec/vectors``, to 1e-12) and agree with the
    reference to 1e-12 on the scripted episodes under ``params`` themselves (which may be a user
    override that no vector uses).
    """
    from nsguard_ref.testing.crosscheck import crosscheck, scripted_episodes
    from nsguard_ref.vectors import CONFORMANCE_TOL, run_vectors

    vec = run_vectors(FastCandidate, tol=CONFORMANCE_TOL)
    cc = crosscheck(FastCandidate(params), scripted_episodes(6, 40), params=params, tol=CONFORMANCE_TOL)
    bad = cc.summary.records - cc.summary.classes["agree"]
    ok = vec.ok and bad == 0
    detail = (
        f"fast guard: {vec.to_text().splitlines()[0]}; scripted episodes under profile {params.profile!r}: "
        f"{cc.summary.records - bad}/{cc.summary.records} agree to {CONFORMANCE_TOL:g}"
    )
    if not vec.ok:
        detail += "\n" + "\n".join(f"  {f}" for f in vec.failures[:10])
    if bad:
        detail += "\n" + cc.to_text()
    return FastCertificate(ok, vec, cc.summary.records, bad, detail)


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
        return len(self._episodes)

    def feed(self, line: int, raw: RawRecord) -> list[RecordResult | AgreeBlock]:
        self._buffer.append((line, raw))
        if len(self._buffer) >= self.batch:
            return self.flush()
        return []

    def flush(self) -> list[RecordResult | AgreeBlock]:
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

        has, gap, vo, seen, missing, steps, episode = t
        rules = {"R1": Track(gap, vo, "obstacle (from the fast guard's state)", seen, missing)} if has else {}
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
        )

    def _state_of(self, tracks: Sequence[_TrackTuple]) -> Any:
        cols = list(zip(*tracks, strict=True)) if tracks else [()] * 7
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


# --------------------------------------------------------------------------------------------
# Aggregation.


def _add_line(ranges: list[list[int]], line: int) -> None:
    """Add ``line`` to run-length ``[first, last]`` ranges (memory grows with runs, not lines)."""
    if ranges and ranges[-1][1] + 1 == line:
        ranges[-1][1] = line
    elif ranges and ranges[-1][0] <= line <= ranges[-1][1]:
        return
    else:
        ranges.append([line, line])


def _merge_ranges(ranges: list[list[int]]) -> list[list[int]]:
    """Sorted, coalesced ``[first, last]`` ranges."""
    out: list[list[int]] = []
    for a, b in sorted(ranges):
        if out and a <= out[-1][1] + 1:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


@dataclass(frozen=True, slots=True)
class AgreeBlock:
    """``records`` verdicts ``agree`` counted at once (the fast engine's robust agreements):
    ``outside_c`` of them lie outside C by at most tol, ``gaps`` follow a gap in their episode's
    steps. :meth:`Summary.add` counts it exactly as that many agreeing :class:`RecordResult`."""

    records: int
    outside_c: int = 0
    gaps: int = 0


def _rank_key(r: RecordResult) -> tuple[float, int]:
    return (r.severity(), -r.line)


@dataclass
class Summary:
    """Counts and worst cases over many records; mergeable, so work can be split by episode.

    Memory is bounded: per-class worst cases are kept to ``top``; invalid records and exactly
    decided lines are listed up to :data:`LIST_CAP` (all are counted).
    """

    top: int = 5
    records: int = 0
    classes: dict[str, int] = field(default_factory=lambda: dict.fromkeys(CLASSES, 0))
    command_classes: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COMMAND_CLASSES, 0))
    unsafe_rules: dict[str, int] = field(default_factory=dict)
    mismatch_rules: dict[str, int] = field(default_factory=dict)
    conservative_rules: dict[str, int] = field(default_factory=dict)
    exact_count: int = 0
    exact_lines: list[int] = field(default_factory=list)
    invalid: list[RecordResult] = field(default_factory=list)
    invalid_ranges: list[list[int]] = field(default_factory=list)
    agree_outside_c: int = 0
    gaps: int = 0
    reference_failures: int = 0
    episodes: int = 0
    worst: dict[str, list[tuple[tuple[float, int], RecordResult]]] = field(
        default_factory=lambda: {"unsafe": [], "bound_mismatch": [], "conservative": []}
    )

    def add(self, r: RecordResult | AgreeBlock) -> None:
        """Count one verdict (or a block of agreeing ones)."""
        if isinstance(r, AgreeBlock):
            self.records += r.records
            self.classes["agree"] += r.records
            self.command_classes["agree"] += r.records
            self.agree_outside_c += r.outside_c
            self.gaps += r.gaps
            return
        self.records += 1
        self.classes[r.cls] += 1
        if r.cls == "invalid":
            if len(self.invalid) < LIST_CAP:
                self.invalid.append(r)
            _add_line(self.invalid_ranges, r.line)
            return
        assert r.command_class is not None
        self.command_classes[r.command_class] += 1
        if r.command_class == "unsafe":
            for rule in r.rules:
                self.unsafe_rules[rule] = self.unsafe_rules.get(rule, 0) + 1
        elif r.command_class == "conservative":
            for rule in r.rules:
                self.conservative_rules[rule] = self.conservative_rules.get(rule, 0) + 1
        elif r.violation > 0.0:
            self.agree_outside_c += 1
        for rule in r.mismatched_rules:
            self.mismatch_rules[rule] = self.mismatch_rules.get(rule, 0) + 1
        if r.exact:
            self.exact_count += 1
            if len(self.exact_lines) < LIST_CAP:
                self.exact_lines.append(r.line)
        if r.gap_steps:
            self.gaps += 1
        if r.reference_status != "ok":
            self.reference_failures += 1
        heap = self.worst.get(r.cls)
        if heap is not None:
            item = (_rank_key(r), r)
            if len(heap) < self.top:
                heapq.heappush(heap, item)
            elif item[0] > heap[0][0]:
                heapq.heapreplace(heap, item)

    def merge(self, other: Summary) -> None:
        """Add ``other``'s counts and worst cases (the result does not depend on the split)."""
        self.records += other.records
        for name in ("classes", "command_classes", "unsafe_rules", "mismatch_rules", "conservative_rules"):
            mine, theirs = getattr(self, name), getattr(other, name)
            for k, v in theirs.items():
                mine[k] = mine.get(k, 0) + v
        self.exact_count += other.exact_count
        self.exact_lines = sorted(self.exact_lines + other.exact_lines)[:LIST_CAP]
        self.invalid = sorted(self.invalid + other.invalid, key=lambda r: r.line)[:LIST_CAP]
        self.invalid_ranges = _merge_ranges(self.invalid_ranges + other.invalid_ranges)
        self.agree_outside_c += other.agree_outside_c
        self.gaps += other.gaps
        self.reference_failures += other.reference_failures
        self.episodes += other.episodes
        for cls, heap in other.worst.items():
            merged = sorted(self.worst[cls] + heap, key=lambda it: it[0], reverse=True)[: self.top]
            heapq.heapify(merged)
            self.worst[cls] = merged

    def finish(self) -> None:
        """Put the listed lines in file order (after adding records out of order)."""
        self.exact_lines.sort()
        self.invalid.sort(key=lambda r: r.line)
        self.invalid_ranges = _merge_ranges(self.invalid_ranges)

    def worst_cases(self, cls: str) -> list[RecordResult]:
        """The worst records of ``cls`` (unsafe, bound_mismatch, conservative), worst first."""
        return [r for _, r in sorted(self.worst[cls], key=lambda it: it[0], reverse=True)]

    @property
    def ok(self) -> bool:
        """No unsafe and no invalid record."""
        return self.classes["unsafe"] == 0 and self.classes["invalid"] == 0

    def rule_table(self) -> dict[str, dict[str, int]]:
        """Per rule: unsafe (violated rows), bound_mismatch, conservative (over-enforced rows)."""
        rules = [r.rule for r in TABLE.rows]
        names = list(
            dict.fromkeys([*rules, *self.unsafe_rules, *self.mismatch_rules, *self.conservative_rules])
        )
        return {
            rule: {
                "unsafe": self.unsafe_rules.get(rule, 0),
                "bound_mismatch": self.mismatch_rules.get(rule, 0),
                "conservative": self.conservative_rules.get(rule, 0),
            }
            for rule in names
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "records": self.records,
            "episodes": self.episodes,
            "classes": dict(self.classes),
            "command_classes": dict(self.command_classes),
            "rules": self.rule_table(),
            "exact": {"count": self.exact_count, "lines": list(self.exact_lines)},
            "agree_outside_c": self.agree_outside_c,
            "step_gaps": self.gaps,
            "reference_failures": self.reference_failures,
            "invalid": [r.to_dict() for r in self.invalid],
            "invalid_lines": [list(r) for r in self.invalid_ranges],
            "worst": {cls: [r.to_dict() for r in self.worst_cases(cls)] for cls in self.worst},
        }


# --------------------------------------------------------------------------------------------
# The report.


@dataclass
class Report:
    """A finished check: the summary plus what was checked and how.

    Attributes
    ----------
    summary
        Counts and worst cases.
    source
        The trace file (or ``"<crosscheck>"``).
    profile, tol, engine, jobs
        How it was checked.
    seconds
        Wall time of the check.
    worst_files
        Replayable scene file written for each worst case, by line.
    """

    summary: Summary
    source: str
    profile: str
    tol: float
    engine: str = "reference"
    jobs: int = 1
    seconds: float = 0.0
    worst_files: dict[int, str] = field(default_factory=dict)
    engine_stats: dict[str, int] = field(default_factory=dict)
    certificate: str | None = None
    stream_error: TraceStreamError | None = None
    files: tuple[str, ...] = ()
    """The archive's files, in order, when several were checked as one trace
    (:mod:`nsguard_ref.archive`); lines are numbered through them (:func:`iter_files`)."""

    @property
    def ok(self) -> bool:
        return self.summary.ok and self.stream_error is None

    @property
    def exit_code(self) -> int:
        """3 when the trace's stream broke (every verdict before the break is kept), else 1 on
        any unsafe or invalid record, else 0."""
        if self.stream_error is not None:
            return STREAM_ERROR_EXIT
        return 0 if self.ok else 1

    @property
    def records_per_s(self) -> float:
        return self.summary.records / self.seconds if self.seconds > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        d = {
            "source": self.source,
            "profile": self.profile,
            "tol": self.tol,
            "engine": self.engine,
            "jobs": self.jobs,
            "seconds": self.seconds,
            "records_per_s": self.records_per_s if math.isfinite(self.records_per_s) else None,
            "ok": self.ok,
            "exit_code": self.exit_code,
            **self.summary.to_dict(),
            "worst_files": {str(k): v for k, v in sorted(self.worst_files.items())},
        }
        if self.stream_error is not None:
            e = self.stream_error
            d["stream_error"] = {
                "path": e.path,
                "offset": e.offset,
                "lines_read": e.lines,
                "records_checked": self.summary.records,
                "message": str(e),
            }
        if self.engine_stats:
            d["engine_stats"] = dict(self.engine_stats)
        if self.certificate is not None:
            d["engine_certificate"] = self.certificate
        return d

    # -- text ----------------------------------------------------------------------------------
    def _case_line(self, r: RecordResult) -> str:
        assert r.candidate is not None and r.expected is not None
        what = {
            "unsafe": f"outside C by {r.violation:.3g}",
            "bound_mismatch": "; ".join(
                f"{m.rule} {m.bound} {m.candidate!r} vs {m.reference!r}" for m in r.mismatches
            ),
            "conservative": f"{r.distance:.3g} from x*",
        }[r.cls]
        rules = ",".join(r.named_rules) or "-"
        exact = " (exact)" if r.exact else ""
        replay = f"  replay: {self.worst_files[r.line]}" if r.line in self.worst_files else ""
        return (
            f"  line {r.line} ({r.episode}, step {r.step}): "
            f"candidate ({r.candidate[0]!r}, {r.candidate[1]!r}) "
            f"reference ({r.expected[0]!r}, {r.expected[1]!r}); {what}; rules {rules}{exact}{replay}"
        )

    def to_text(self) -> str:
        s = self.summary
        out = [
            f"check {self.source}: {s.records} records, {s.episodes} episodes "
            f"(profile {self.profile}, tol {self.tol:g}, engine {self.engine}, jobs {self.jobs}, "
            f"{self.seconds:.2f} s, {self.records_per_s:,.0f} records/s)",
        ]
        if self.engine_stats and self.engine != "reference":
            out.append("engine records: " + ", ".join(f"{k} {v}" for k, v in self.engine_stats.items()))
        out += ["", "class           records"]
        for cls in reversed(CLASSES):
            out.append(f"  {cls:<14}{s.classes[cls]:>8}")
        cc = ", ".join(f"{k} {v}" for k, v in s.command_classes.items())
        out.append(f"command alone: {cc}")
        out.append("")
        out.append("rule   unsafe  bound_mismatch  conservative")
        for rule, row in s.rule_table().items():
            out.append(f"  {rule:<5}{row['unsafe']:>6}{row['bound_mismatch']:>16}{row['conservative']:>14}")
        out.append("")
        out.append(
            f"decided exactly (candidate within {max(self.tol, EXACT_BAND_MIN):g} of the boundary of C): "
            f"{s.exact_count}" + (f" (lines {_lines(s.exact_lines)})" if s.exact_lines else "")
        )
        if s.agree_outside_c:
            out.append(f"agree but outside C by at most tol: {s.agree_outside_c}")
        if s.gaps:
            out.append(f"records after a gap in the step sequence: {s.gaps}")
        if s.reference_failures:
            out.append(
                f"records where the reference projection failed (x* = full brake): {s.reference_failures}"
            )
        for cls in ("unsafe", "bound_mismatch", "conservative"):
            cases = s.worst_cases(cls)
            if cases:
                out.append("")
                out.append(f"worst {cls}:")
                out.extend(self._case_line(r) for r in cases)
        if s.invalid:
            out.append("")
            out.append(f"invalid ({s.classes['invalid']}):")
            out.extend(f"  line {r.line}: {r.field}: {r.reason}" for r in s.invalid[:20])
            if s.classes["invalid"] > 20:
                out.append(f"  ... and {s.classes['invalid'] - 20} more (see --json or --report)")
        if self.stream_error is not None:
            out.append("")
            out.append(f"DAMAGED TRACE: {self.stream_error}; {s.records} records checked before it")
        out.append("")
        verdict = (
            "FAILED (damaged trace)"
            if self.stream_error is not None
            else "FAILED (unsafe or invalid records)"
        )
        out.append("result: " + ("ok" if self.ok else verdict))
        return "\n".join(out)

    def to_markdown(self) -> str:
        s = self.summary
        md = [
            f"# Trace check: `{self.source}`",
            "",
            f"- records: {s.records}; episodes: {s.episodes}",
            f"- profile: `{self.profile}`; tolerance: {self.tol:g}; engine: {self.engine}; jobs: {self.jobs}",
            f"- time: {self.seconds:.2f} s ({self.records_per_s:,.0f} records/s)",
            f"- result: **{'ok' if self.ok else 'FAILED'}** (exit code {self.exit_code})",
            *(
                [f"- **damaged trace**: {_md_escape(str(self.stream_error))}; earlier verdicts kept"]
                if self.stream_error is not None
                else []
            ),
            *(
                ["- engine records: " + ", ".join(f"{k} {v}" for k, v in self.engine_stats.items())]
                if self.engine_stats and self.engine != "reference"
                else []
            ),
            "",
            "Classes (precedence invalid > unsafe > bound_mismatch > conservative > agree):",
            "",
            "| class | records |",
            "| --- | ---: |",
        ]
        md += [f"| {cls} | {s.classes[cls]} |" for cls in reversed(CLASSES)]
        md += [
            "",
            "The command alone: " + ", ".join(f"{k} {v}" for k, v in s.command_classes.items()) + ".",
            "",
            "| rule | unsafe (row violated) | bound_mismatch | conservative (row over-enforced) |",
            "| --- | ---: | ---: | ---: |",
        ]
        md += [
            f"| {rule} | {row['unsafe']} | {row['bound_mismatch']} | {row['conservative']} |"
            for rule, row in s.rule_table().items()
        ]
        md += [
            "",
            f"Decided in exact rational arithmetic (candidate within {max(self.tol, EXACT_BAND_MIN):g} "
            f"of the boundary of C): {s.exact_count}"
            + (f" — lines {_lines(s.exact_lines)}." if s.exact_lines else "."),
        ]
        if s.agree_outside_c:
            md.append(f"Agree records outside C by at most the tolerance: {s.agree_outside_c}.")
        if s.gaps:
            md.append(f"Records after a gap in their episode's steps: {s.gaps}.")
        for cls in ("unsafe", "bound_mismatch", "conservative"):
            cases = s.worst_cases(cls)
            if not cases:
                continue
            md += [
                "",
                f"## Worst {cls}",
                "",
                "| line | episode | step | candidate (u, s) | reference x* | departure | rules | exact "
                "| replay |",
                "| ---: | --- | ---: | --- | --- | --- | --- | --- | --- |",
            ]
            for r in cases:
                assert r.candidate is not None and r.expected is not None
                dep = {
                    "unsafe": f"outside C by {r.violation:.3g}",
                    "bound_mismatch": "; ".join(
                        f"{m.bound}: {m.candidate!r} vs {m.reference!r}" for m in r.mismatches
                    ),
                    "conservative": f"{r.distance:.3g} from x*",
                }[cls]
                replay = f"`{self.worst_files[r.line]}`" if r.line in self.worst_files else ""
                md.append(
                    f"| {r.line} | {r.episode} | {r.step} | ({r.candidate[0]!r}, {r.candidate[1]!r}) | "
                    f"({r.expected[0]!r}, {r.expected[1]!r}) | {dep} | {', '.join(r.named_rules) or '-'} | "
                    f"{'yes' if r.exact else ''} | {replay} |"
                )
        if s.invalid:
            md += [
                "",
                f"## Invalid records ({s.classes['invalid']})",
                "",
                "| line | field | reason |",
                "| ---: | --- | --- |",
            ]
            md += [f"| {r.line} | `{r.field}` | {_md_escape(r.reason or '')} |" for r in s.invalid]
            if s.classes["invalid"] > len(s.invalid):
                md.append(f"\n… and {s.classes['invalid'] - len(s.invalid)} more.")
        if self.worst_files:
            md += [
                "",
                "Replay a worst case with the reference: `nsguard-ref guard FILE` (a file holding a "
                "list replays the episode stretch in order; the last scene is the case).",
            ]
        return "\n".join(md) + "\n"


def _lines(lines: Sequence[int], limit: int = 30) -> str:
    head = ", ".join(str(n) for n in lines[:limit])
    return head + (", …" if len(lines) > limit else "")


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


# --------------------------------------------------------------------------------------------
# Progress on a terminal.


class Progress:
    """A one-line progress bar on ``stream`` (drawn only when it is a terminal)."""

    def __init__(self, total: int | None, unit: str, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.total = total
        self.unit = unit
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, done: int, records: int, *, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.2:
            return
        self._last = now
        rate = records / max(now - self.t0, 1e-9)
        if self.total:
            frac = min(1.0, done / self.total)
            bar = "#" * int(30 * frac)
            eta = (now - self.t0) * (1 - frac) / frac if frac > 0 else 0.0
            text = (
                f"\rcheck [{bar:<30}] {100 * frac:5.1f}%  {records:,} records  {rate:,.0f}/s  "
                f"ETA {eta:5.0f} s"
            )
        else:
            text = f"\rcheck {records:,} records  {rate:,.0f}/s"
        self.stream.write(text)
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _progress_total(path: str | os.PathLike[str]) -> tuple[int | None, str]:
    name = os.fspath(path).lower()
    if name.endswith(".gz"):
        return None, "records"
    if name.endswith(".parquet"):
        try:
            pq = importlib.import_module("pyarrow.parquet")
            return int(pq.ParquetFile(os.fspath(path)).metadata.num_rows), "rows"
        except Exception:
            return None, "rows"
    return os.path.getsize(path), "bytes"


def _advance(raw: RawRecord) -> int:
    return len(raw) + 1 if isinstance(raw, bytes) else 1


# --------------------------------------------------------------------------------------------
# Checking a trace file.


@dataclass(frozen=True)
class CheckConfig:
    """How to check a trace: the profile, the tolerance, how many worst cases to keep, the engine
    (``reference`` or ``fast``) and the fast engine's batch and audit period (what each process of
    :func:`check_trace`, and each task of :mod:`nsguard_ref.archive`, is handed)."""

    params: Params
    tol: float
    top: int
    engine: str
    fast_batch: int = 8192
    audit_every: int = 256


class _ReferenceChecker:
    """Every record through the reference guard, one at a time."""

    def __init__(self, config: CheckConfig) -> None:
        self.replayer = Replayer(ReferenceEngine(Guard(params=config.params)), Classifier(TABLE, config.tol))
        self.stats = {"reference": 0}

    @property
    def episodes(self) -> int:
        return self.replayer.episodes

    def feed(self, line: int, raw: RawRecord) -> list[RecordResult]:
        self.stats["reference"] += 1
        return [self.replayer.feed(line, decode_raw(line, raw))]

    def flush(self) -> list[RecordResult]:
        return []


def make_checker(config: CheckConfig) -> _ReferenceChecker | FastReplayer:
    """A record checker for ``config``'s engine: ``feed(line, raw)`` records in order, then ``flush()``."""
    if config.engine == "reference":
        return _ReferenceChecker(config)
    if config.engine == "fast":
        return FastReplayer(
            config.params,
            Classifier(TABLE, config.tol),
            batch=config.fast_batch,
            audit_every=config.audit_every,
        )
    raise NsguardError(f"engine: unknown engine {config.engine!r}; expected one of {', '.join(ENGINES)}")


def _check_serial(
    path: str | os.PathLike[str], config: CheckConfig, progress: Progress
) -> tuple[Summary, dict[str, int]]:
    checker = make_checker(config)
    summary = Summary(top=config.top)
    done = 0
    broken: TraceStreamError | None = None
    if isinstance(checker, FastReplayer) and _parquet_by_columns(path):
        columnar = importlib.import_module("nsguard_ref.columnar")
        batches = iter_parquet_batches(path)
        next(batches)  # the schema
        for first, batch in batches:
            for r in checker.flush():
                summary.add(r)
            lines = range(first, first + batch.num_rows)
            for r in checker.feed_columns(columnar.decode_parquet_batch(batch, lines)):
                summary.add(r)
            done = first + batch.num_rows - 1
            progress.update(done, done)
        for r in checker.flush():
            summary.add(r)
        summary.episodes = checker.episodes
        return summary, dict(checker.stats)
    try:
        for line, raw in iter_raw(path):
            for r in checker.feed(line, raw):
                summary.add(r)
            done += _advance(raw)
            progress.update(done, line)
    except TraceStreamError as exc:
        broken = exc  # keep every verdict reached; the report says where the stream broke
    for r in checker.flush():
        summary.add(r)
    summary.episodes = checker.episodes
    if broken is not None:
        raise _Broken(summary, dict(checker.stats), broken)
    return summary, dict(checker.stats)


class _Broken(Exception):
    """Carries the partial result of a check whose trace stream broke."""

    def __init__(self, summary: Summary, stats: dict[str, int], error: TraceStreamError) -> None:
        super().__init__(str(error))
        self.summary, self.stats, self.error = summary, stats, error


_WORKER_ROW_GROUP_MAX: Final = 65_536
"""Largest Parquet row group a worker reads whole (larger ones are sent as column batches)."""


def _parquet_message(checker: FastReplayer, msg: tuple[Any, ...], files: dict[str, Any]) -> list[Any]:
    columnar = importlib.import_module("nsguard_ref.columnar")
    if msg[0] == "columns":
        _, lines, batch = msg
        return checker.feed_columns(columnar.decode_parquet_batch(batch, lines))
    _, path, group, first, idx = msg
    pf = files.get(path)
    if pf is None:
        pq = importlib.import_module("pyarrow.parquet")
        pf = files[path] = pq.ParquetFile(path, pre_buffer=False)
    pa = importlib.import_module("pyarrow")
    table = pf.read_row_group(group).take(pa.array(idx, type=pa.int64())).combine_chunks()
    out: list[Any] = []
    done = 0
    for batch in table.to_batches():
        lines = [first + i for i in idx[done : done + batch.num_rows]]
        out.extend(checker.feed_columns(columnar.decode_parquet_batch(batch, lines)))
        done += batch.num_rows
    return out


def _worker(config: CheckConfig, inbox: Any, outbox: Any) -> None:
    files: dict[str, Any] = {}
    try:
        checker = make_checker(config)
        summary = Summary(top=config.top)
        while True:
            batch = inbox.get()
            if batch is None:
                break
            if isinstance(batch, tuple):  # Parquet rows: ("columns", rows, batch) or ("row_group", ...)
                if not isinstance(checker, FastReplayer):
                    raise NsguardError("check worker: column batches need the fast engine")
                for r in checker.flush():
                    summary.add(r)
                for r in _parquet_message(checker, batch, files):
                    summary.add(r)
                continue
            for line, raw in batch:
                for r in checker.feed(line, raw):
                    summary.add(r)
        for r in checker.flush():
            summary.add(r)
        summary.episodes = checker.episodes
        outbox.put(("ok", summary, dict(checker.stats)))
    except BaseException:
        outbox.put(("error", traceback.format_exc(), {}))


def episode_of(raw: RawRecord) -> str | None:
    """The episode id of a raw trace record (``None`` when it has none): how work is split."""
    ep = raw_episode(raw)
    if ep is None and isinstance(raw, bytes):
        item = decode_raw(0, raw)  # rare: an unusual spelling of the key; decode it properly
        if isinstance(item, TraceRecord):
            ep = item.episode
    return ep


def _check_parallel(
    path: str | os.PathLike[str], config: CheckConfig, jobs: int, progress: Progress, batch_size: int = 256
) -> tuple[Summary, dict[str, int]]:
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
    inboxes = [ctx.Queue(maxsize=8) for _ in range(jobs)]
    outbox = ctx.Queue()
    workers = [ctx.Process(target=_worker, args=(config, q, outbox), daemon=True) for q in inboxes]
    for w in workers:
        w.start()
    owner: dict[str | None, int] = {}
    buffers: list[list[tuple[int, RawRecord]]] = [[] for _ in range(jobs)]
    done = records = 0
    broken: TraceStreamError | None = None
    try:
        try:
            if config.engine == "fast" and _parquet_by_columns(path):
                records = _route_parquet(path, jobs, inboxes, workers, owner, progress)
            pairs = iter_raw(path) if not records else iter(())
            for line, raw in pairs:
                ep = episode_of(raw)
                k = owner.get(ep)
                if k is None:
                    k = owner[ep] = len(owner) % jobs  # whole episodes, round robin on first sight
                buf = buffers[k]
                buf.append((line, raw))
                if len(buf) >= batch_size:
                    _put(inboxes[k], buf, workers)
                    buffers[k] = []
                done += _advance(raw)
                records += 1
                progress.update(done, records)
        except TraceStreamError as exc:
            broken = exc  # the workers still check every record read before the break
        for k in range(jobs):
            if buffers[k]:
                _put(inboxes[k], buffers[k], workers)
            _put(inboxes[k], None, workers)
        summary = Summary(top=config.top)
        stats: dict[str, int] = {}
        for _ in range(jobs):
            status, payload, worker_stats = _get(outbox, workers)
            if status != "ok":
                raise NsguardError(f"check worker failed:\n{payload}")
            summary.merge(payload)
            for k, v in worker_stats.items():
                stats[k] = stats.get(k, 0) + v
    finally:
        for w in workers:
            w.join(timeout=5)
            if w.is_alive():
                w.terminate()
    summary.finish()
    if broken is not None:
        raise _Broken(summary, stats, broken)
    return summary, stats


def _parquet_by_columns(path: str | os.PathLike[str]) -> bool:
    """A Parquet trace in the layout :class:`~nsguard_ref.trace.TraceWriter` writes (read by
    columns on the fast engine; any other Parquet file is read row by row)."""
    if trace_format(path) != "parquet":
        return False
    columnar = importlib.import_module("nsguard_ref.columnar")
    pq = importlib.import_module("pyarrow.parquet")
    return bool(columnar.is_trace_layout(pq.read_schema(os.fspath(path))))


def _route_parquet(
    path: str | os.PathLike[str],
    jobs: int,
    inboxes: Sequence[Any],
    workers: Sequence[Any],
    owner: dict[str | None, int],
    progress: Progress,
) -> int:
    """Send each Parquet row group's rows to their episodes' workers: the row group's number and
    the rows' indices (the worker reads them itself; this process reads only the episode ids),
    or, for row groups too large to read whole in a worker, the rows as column batches."""
    pq = importlib.import_module("pyarrow.parquet")
    with pq.ParquetFile(os.fspath(path), pre_buffer=False) as pf:
        meta = pf.metadata
        if all(meta.row_group(g).num_rows <= _WORKER_ROW_GROUP_MAX for g in range(meta.num_row_groups)):
            first, rows = 1, 0
            for g in range(meta.num_row_groups):
                ids = pf.read_row_group(g, columns=["scene.episode"]).column("scene")
                episodes = ids.combine_chunks().field("episode").to_pylist()
                per: list[list[int]] = [[] for _ in range(jobs)]
                for i, ep in enumerate(episodes):
                    k = owner.get(ep)
                    if k is None:
                        k = owner[ep] = len(owner) % jobs
                    per[k].append(i)
                for k, idx in enumerate(per):
                    if idx:
                        _put(inboxes[k], ("row_group", os.fspath(path), g, first, idx), workers)
                first += len(episodes)
                rows += len(episodes)
                progress.update(rows, rows)
            return rows
    pa = importlib.import_module("pyarrow")
    batches = iter_parquet_batches(path)
    next(batches)
    rows = 0
    for first, batch in batches:
        per = [[] for _ in range(jobs)]
        episodes = batch.column("scene").field("episode").to_pylist()
        for i, ep in enumerate(episodes):
            k = owner.get(ep)
            if k is None:
                k = owner[ep] = len(owner) % jobs
            per[k].append(i)
        for k, idx in enumerate(per):
            if idx:
                sub = batch.take(pa.array(idx, type=pa.int64()))
                _put(inboxes[k], ("columns", [first + i for i in idx], sub), workers)
        rows += batch.num_rows
        progress.update(first + batch.num_rows - 1, rows)
    return rows


def _put(q: Any, item: Any, workers: Sequence[Any]) -> None:
    while True:
        try:
            q.put(item, timeout=1.0)
            return
        except queue_mod.Full:
            if not all(w.is_alive() for w in workers):
                raise NsguardError("a check worker exited unexpectedly") from None


def _get(q: Any, workers: Sequence[Any]) -> Any:
    while True:
        try:
            return q.get(timeout=1.0)
        except queue_mod.Empty:
            if not any(w.is_alive() for w in workers):
                try:
                    return q.get(timeout=1.0)
                except queue_mod.Empty:
                    raise NsguardError("check workers exited without a result") from None


def check_trace(
    path: str | os.PathLike[str],
    *,
    profile: str = "paper",
    params: Params | None = None,
    override: str | Path | Mapping[str, Any] | None = None,
    tol: float = DEFAULT_TOL,
    jobs: int = 1,
    engine: str = "reference",
    top: int = 5,
    progress: TextIO | None = None,
    fast_batch: int = 8192,
    audit_every: int = 256,
) -> Report:
    """Check a trace file against the reference; see the module docstring for the classes.

    Parameters
    ----------
    path
        A JSON Lines or Parquet trace (``spec/trace.schema.json``).
    profile, params, override
        The reference's parameters: a profile name, or resolved :class:`Params`, plus an optional
        TOML override (as :func:`nsguard_ref.params.load_params`).
    tol
        Agreement tolerance.
    jobs
        Worker processes; episodes are spread over them whole, so the result is the same for
        every ``jobs``.
    engine
        ``"reference"``: the reference guard for every record. ``"fast"``: the fast guard
        (:class:`FastReplayer`), after :func:`certify_fast` has passed for these parameters;
        fragile verdicts and stretches where the fast guard's projection failed are re-decided
        by the reference, so the classes are those of the reference path.
    top
        Worst cases kept per class.
    progress
        Stream for the progress bar (drawn only if it is a terminal); ``None`` = stderr.
    fast_batch, audit_every
        Fast engine only: records per batch, and records between two audits against the
        reference.

    Returns
    -------
    Report
        Counts, worst cases, timing. :attr:`Report.exit_code` is 1 on any unsafe or invalid record.

    Raises
    ------
    NsguardError
        On a bad argument or an unreadable file format (not on bad records: those are counted).
    OSError
        If the file cannot be read.
    """
    from nsguard_ref.params import load_params

    if not isinstance(jobs, int) or jobs < 1:
        raise NsguardError(f"jobs: must be an integer >= 1 (got {jobs!r})")
    Classifier(TABLE, tol)  # validates tol
    resolved = params if params is not None else load_params(profile, override)
    if engine not in ENGINES:
        raise NsguardError(f"engine: unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    config = CheckConfig(resolved, float(tol), top, engine, fast_batch, audit_every)
    t0 = time.perf_counter()
    certificate = None
    if engine == "fast":
        certificate = certify_fast(resolved)
        if not certificate.ok:
            raise NsguardError(f"engine fast: not certified, use --engine reference\n{certificate}")
    total, unit = _progress_total(path)
    bar = Progress(total, unit, progress)
    broken: TraceStreamError | None = None
    try:
        if jobs == 1:
            summary, stats = _check_serial(path, config, bar)
        else:
            summary, stats = _check_parallel(path, config, jobs, bar)
    except _Broken as exc:
        summary, stats, broken = exc.summary, exc.stats, exc.error
    finally:
        bar.close()
    summary.finish()
    return Report(
        summary=summary,
        source=os.fspath(path),
        profile=resolved.profile,
        tol=float(tol),
        engine=engine,
        jobs=jobs,
        seconds=time.perf_counter() - t0,
        engine_stats=stats,
        certificate=None if certificate is None else certificate.detail,
        stream_error=broken,
    )


# --------------------------------------------------------------------------------------------
# Worst cases as replayable scenes.


def _replay_windows(report: Report) -> dict[int, tuple[str, int, str]]:
    out: dict[int, tuple[str, int, str]] = {}
    for cls in ("unsafe", "bound_mismatch", "conservative"):
        for rank, r in enumerate(report.summary.worst_cases(cls), start=1):
            if r.episode is None or r.replay_from is None:
                continue
            out[r.line] = (r.episode, r.replay_from, f"{cls}-{rank:02d}-line{r.line}.json")
    return out


def write_worst_cases(report: Report, out_dir: str | os.PathLike[str]) -> dict[int, str]:
    """Write each worst case as a scene file the reference replays: ``nsguard-ref guard FILE``.

    A case whose reference state was empty before it is written as one scene; otherwise as a JSON
    list: the stretch of its episode from the last record with an empty state up to the case
    (the last scene), so replaying the list in order reproduces the reference's state. The
    trace is read a second time, as a stream, for that.

    Returns
    -------
    dict
        Written file path by the case's line; also stored in :attr:`Report.worst_files`.
    """
    windows = _replay_windows(report)
    if not windows:
        return {}
    if report.source == "<crosscheck>":
        raise NsguardError("write_worst_cases: a crosscheck report has no trace file to replay from")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    collected: dict[int, list[dict[str, Any]]] = {line: [] for line in windows}
    last_step: dict[int, int] = {}
    first = min(start for _, start, _ in windows.values())
    last = max(windows)
    for line, raw in iter_files(report.files) if report.files else iter_raw(report.source):
        if line < first:
            continue
        if line > last:
            break
        wanted = [case for case, (_, start, _) in windows.items() if start <= line <= case]
        if not wanted:
            continue
        item = decode_raw(line, raw)
        if not isinstance(item, TraceRecord):
            continue
        for case in wanted:
            ep, _, _ = windows[case]
            if item.episode != ep:
                continue
            if case in last_step and item.step <= last_step[case]:
                continue  # out of order: it was invalid in the check and did not advance the state
            last_step[case] = item.step
            collected[case].append(item.scene.to_dict())
    written: dict[int, str] = {}
    for case, (_, _, name) in windows.items():
        scenes = collected[case]
        if not scenes:
            continue
        path = out / name
        payload: Any = scenes[0] if len(scenes) == 1 else scenes
        path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        written[case] = os.fspath(path)
    report.worst_files.update(written)
    return written
