r"""Conformance of a guard written in any language: ``nsguard-ref conform -- CMD [ARGS...]``.

The candidate is an executable speaking the protocol ``nsguard-ref/conform/v1``
(``spec/conform.schema.json``, ``docs/conform-protocol.md``): one JSON request per line on its
stdin, one JSON response per line on its stdout. :func:`conform` starts it and

1. runs every conformance vector (``spec/vectors``) through it with
   :func:`nsguard_ref.vectors.run_vectors` — the same runner, tolerance (1e-12) and pass rule
   as ``nsguard-ref vectors --run``;
2. for each profile, streams seeded scenes and episodes through it (:mod:`nsguard_ref.testing.stream`,
   plus hypothesis-drawn scenes from :mod:`nsguard_ref.testing.strategies`), writes what it
   answered as a trace and classifies that trace with :func:`nsguard_ref.oracle.check_trace` —
   exactly as ``nsguard-ref check`` does (agree / unsafe / conservative / bound_mismatch /
   invalid, exact rational decisions at the boundary of C; the certified fast engine with every
   fragile verdict re-decided by the reference);
3. shrinks the worst failure of the most severe class to a small scene (or short episode) that
   still fails the same way (:func:`shrink`), writes it as a replayable JSON file and prints it.

The candidate's own failures are verdicts too: a reply that is not JSON, has the wrong ``id`` or
no valid command is ``invalid``; a crash (exit, closed pipe) or a reply that does not come within
``timeout_s`` kills the process, counts as ``invalid`` with the request and the candidate's
stderr tail, and the candidate is restarted (at most ``max_restarts`` times) for the rest. The
runner never waits longer than ``timeout_s`` for any one reply.

Tolerance. Classification uses ``check``'s tolerance (default 1e-9 in command and bound units).
A port that rounds like the reference (IEEE double, no contraction, ``math.hypot``'s rounding
for distances — the C guard's ``nsg_hypot``) agrees far inside it; a port using the C library's
``hypot`` differs by an ulp in about one distance in two hundred, which moves a bound by ~1e-15
(absorbed) except when the distance sits exactly on a gate threshold (then the verdict differs,
and the conformance vectors at the corridor edge show it).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import selectors
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Any, Final

from nsguard_ref.constraints import BOUND_NAMES, TABLE
from nsguard_ref.errors import NsguardError, SceneError
from nsguard_ref.oracle import DEFAULT_TOL, RecordResult, Report, check_trace
from nsguard_ref.params import PROFILES, Params, load_params
from nsguard_ref.scene import Command, Ego, Scene, TrafficLight
from nsguard_ref.testing import stream
from nsguard_ref.vectors import CONFORMANCE_TOL, ConformanceReport, run_vectors

__all__ = [
    "PROTOCOL",
    "Candidate",
    "CandidateFailure",
    "ConformReport",
    "Plan",
    "ProfileResult",
    "Shrunk",
    "conform",
    "hypothesis_scenes",
    "replay",
    "shrink",
]

PROTOCOL: Final = "nsguard-ref/conform/v1"
"""The protocol name a candidate must answer ``hello`` with."""

BATCH: Final = 512
"""Requests written before their replies are read (pipelining)."""

SEVERITY: Final = ("invalid", "unsafe", "bound_mismatch", "conservative")
"""Failure classes, most severe first: the one shrunk is the worst case of the first present."""


class CandidateFailure(NsguardError):
    """The candidate crashed, timed out or broke the protocol (its process is restarted)."""

    def __init__(self, kind: str, detail: str, request: Mapping[str, Any] | None = None) -> None:
        self.kind = kind
        self.detail = detail
        self.request = request
        super().__init__(f"candidate {kind}: {detail}")


def _params_message(params: Params) -> dict[str, Any]:
    return dict(params.as_dict())


def _params_key(params: Params) -> str:
    digest = hashlib.sha256(json.dumps(_params_message(params), sort_keys=True).encode()).hexdigest()
    return f"{params.profile}-{digest[:12]}"


class Candidate:
    """The candidate process: started, fed requests in pipelined batches, restarted after a failure.

    Parameters
    ----------
    argv
        The command line (``argv[0]`` is looked up on the PATH).
    timeout_s
        Longest wait for any one reply.
    max_restarts
        Restarts allowed after crashes or timeouts before :meth:`exchange` gives up.
    """

    def __init__(self, argv: Sequence[str], *, timeout_s: float = 10.0, max_restarts: int = 3) -> None:
        if not argv:
            raise NsguardError("conform: no candidate command given (nsguard-ref conform -- CMD [ARGS...])")
        self.argv = list(argv)
        self.timeout_s = float(timeout_s)
        self.max_restarts = max_restarts
        self.restarts = 0
        self.failures: list[CandidateFailure] = []
        self.name = ""
        self.ops: tuple[str, ...] = ("params", "step")
        self._proc: subprocess.Popen[bytes] | None = None
        self._stderr: IO[bytes] | None = None
        self._params: dict[str, dict[str, Any]] = {}  # key -> params request (re-sent after a restart)
        self._next_id = 0
        self._pending = b""

    # -- process ----------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the process and greet it (``hello``); re-register every parameter set."""
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the process
        try:
            self._proc = subprocess.Popen(
                self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, bufsize=0
            )
        except OSError as exc:
            raise NsguardError(f"conform: cannot start {self.argv[0]!r}: {exc}") from exc
        assert self._proc.stdin is not None and self._proc.stdout is not None
        os.set_blocking(self._proc.stdin.fileno(), False)
        os.set_blocking(self._proc.stdout.fileno(), False)
        self._pending = b""
        hello = self._roundtrip([{"op": "hello", "protocol": PROTOCOL}])[0]
        if isinstance(hello, CandidateFailure):
            raise NsguardError(f"conform: the candidate did not answer hello: {hello.detail}")
        if hello.get("protocol") != PROTOCOL:
            raise NsguardError(
                f"conform: the candidate speaks {hello.get('protocol')!r}, not {PROTOCOL!r} "
                f"(hello reply {hello})"
            )
        self.name = str(hello.get("name", self.argv[0]))
        ops = hello.get("ops")
        if isinstance(ops, list):
            self.ops = tuple(str(o) for o in ops)
        for req in self._params.values():
            reply = self._roundtrip([dict(req)])[0]
            if isinstance(reply, CandidateFailure) or reply.get("ok") is not True:
                raise NsguardError(f"conform: the candidate refused parameters {req['key']!r}: {reply}")

    def close(self) -> None:
        """Say ``bye`` and wait for the process (kill it if it lingers)."""
        proc = self._proc
        if proc is None:
            return
        with contextlib.suppress(Exception):
            if proc.poll() is None:
                self._roundtrip([{"op": "bye"}], timeout_s=min(self.timeout_s, 2.0))
        self._kill()

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        for stream_ in (proc.stdin, proc.stdout):
            with contextlib.suppress(OSError):
                if stream_ is not None:
                    stream_.close()
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=5.0)

    def stderr_tail(self, lines: int = 8) -> str:
        """The last lines the candidate wrote on stderr."""
        if self._stderr is None:
            return ""
        self._stderr.seek(0)
        text = self._stderr.read().decode("utf-8", "replace")
        return "\n".join(text.strip().splitlines()[-lines:])

    def __enter__(self) -> Candidate:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- requests ---------------------------------------------------------------------------------
    def register(self, params: Params) -> str:
        """Send ``params`` once (op ``params``); the key later steps name."""
        key = _params_key(params)
        if key not in self._params:
            req = {"op": "params", "key": key, "profile": params.profile, "values": _params_message(params)}
            self._params[key] = req
            reply = self.exchange([req])[0]
            if isinstance(reply, CandidateFailure) or reply.get("ok") is not True:
                raise NsguardError(
                    f"conform: the candidate refused parameters of profile {params.profile!r}: {reply}"
                )
        return key

    def exchange(self, requests: Sequence[Mapping[str, Any]]) -> list[dict[str, Any] | CandidateFailure]:
        """Send ``requests``, return one reply (or failure) each, in order.

        After a crash, a timeout or a reply out of step the failing request gets a
        :class:`CandidateFailure`, the process is restarted and the remaining requests go to the
        new process, except those continuing the failed request's episode (``state`` handle),
        which fail as ``"skipped"`` (the candidate lost that episode's state).
        """
        results: list[dict[str, Any] | CandidateFailure | None] = [None] * len(requests)
        lost: set[str] = set()
        pos = 0
        while pos < len(requests):
            run = []
            for i in range(pos, len(requests)):
                handle = requests[i].get("state")
                if handle is not None and str(handle) in lost:
                    results[i] = CandidateFailure(
                        "skipped", "the candidate was restarted within this episode", requests[i]
                    )
                else:
                    run.append(i)
            if not run:
                break
            if self._proc is None:
                self._restart()
            replies = self._roundtrip([requests[i] for i in run])
            for i, rep in zip(run, replies, strict=False):
                results[i] = rep
            fatal = next(
                (
                    k
                    for k, rep in enumerate(replies)
                    if isinstance(rep, CandidateFailure) and rep.kind != "malformed"
                ),
                None,
            )
            if fatal is None:
                break
            failure = replies[fatal]
            assert isinstance(failure, CandidateFailure)
            self.failures.append(failure)
            handle = requests[run[fatal]].get("state")
            if handle is not None:
                lost.add(str(handle))
            self._kill()
            pos = run[fatal] + 1
        return [
            r if r is not None else CandidateFailure("skipped", "not run", requests[i])
            for i, r in enumerate(results)
        ]

    def _restart(self) -> None:
        if self.restarts >= self.max_restarts:
            raise NsguardError(
                f"conform: gave up after {self.restarts} restarts of the candidate "
                f"(last failure: {self.failures[-1] if self.failures else 'none'})"
            )
        self.restarts += 1
        self.start()

    def _roundtrip(
        self, requests: Sequence[Mapping[str, Any]], timeout_s: float | None = None
    ) -> list[dict[str, Any] | CandidateFailure]:
        """Write every request, read as many lines; stop at the first crash or timeout."""
        proc = self._proc
        assert proc is not None and proc.stdin is not None and proc.stdout is not None
        limit = self.timeout_s if timeout_s is None else timeout_s
        ids = []
        chunks = []
        for req in requests:
            self._next_id += 1
            ids.append(self._next_id)
            chunks.append(json.dumps({**req, "id": self._next_id}, allow_nan=True, separators=(",", ":")))
        data = ("\n".join(chunks) + "\n").encode("utf-8")
        sent = 0
        replies: list[dict[str, Any] | CandidateFailure] = []
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        sel.register(proc.stdin, selectors.EVENT_WRITE)
        writing = True
        last = time.monotonic()
        try:
            while len(replies) < len(requests):
                if time.monotonic() - last > limit:
                    req = requests[len(replies)]
                    replies.append(
                        CandidateFailure("timeout", f"no reply within {limit:g} s{self._tail()}", req)
                    )
                    return replies
                events = sel.select(timeout=min(0.25, limit))
                for _key, mask in events:
                    if mask & selectors.EVENT_WRITE and writing:
                        try:
                            n = os.write(proc.stdin.fileno(), data[sent : sent + 65536])
                        except BlockingIOError:
                            n = 0
                        except (BrokenPipeError, OSError):
                            replies.append(self._crash(requests[len(replies)]))
                            return replies
                        sent += n
                        last = time.monotonic() if n else last
                        if sent >= len(data):
                            sel.unregister(proc.stdin)
                            writing = False
                    if mask & selectors.EVENT_READ:
                        try:
                            chunk = os.read(proc.stdout.fileno(), 1 << 16)
                        except BlockingIOError:
                            continue
                        if not chunk:
                            replies.append(self._crash(requests[len(replies)]))
                            return replies
                        last = time.monotonic()
                        self._pending += chunk
                        *lines, self._pending = self._pending.split(b"\n")
                        for k, raw in enumerate(lines):
                            if len(replies) == len(requests):  # more lines than requests: kept for
                                self._pending = b"\n".join([*lines[k:], self._pending])  # the next id check
                                break
                            rep = self._decode(raw, ids[len(replies)], requests[len(replies)])
                            replies.append(rep)
                            if isinstance(rep, CandidateFailure) and rep.kind == "desync":
                                return replies
        finally:
            sel.close()
        return replies

    def _tail(self) -> str:
        tail = self.stderr_tail()
        return f"; stderr: {tail}" if tail else ""

    def _crash(self, req: Mapping[str, Any]) -> CandidateFailure:
        proc = self._proc
        code = None
        if proc is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                code = proc.wait(timeout=1.0)
        return CandidateFailure("crash", f"the candidate exited (code {code}){self._tail()}", req)

    @staticmethod
    def _decode(raw: bytes, want: int, req: Mapping[str, Any]) -> dict[str, Any] | CandidateFailure:
        try:
            obj = json.loads(raw)
        except ValueError as exc:
            return CandidateFailure("malformed", f"not JSON ({exc}): {raw[:200]!r}", req)
        if not isinstance(obj, dict):
            return CandidateFailure("malformed", f"not a JSON object: {raw[:200]!r}", req)
        if obj.get("id") != want:
            return CandidateFailure("desync", f"reply id {obj.get('id')!r} for request {want}", req)
        return obj


# --------------------------------------------------------------------------------------------
# Replies as guard outputs.


def _output(reply: Mapping[str, Any]) -> tuple[Command, dict[str, float] | None]:
    """The command and bounds of a step reply; :class:`SceneError` names what is wrong."""
    if "error" in reply:
        raise SceneError("output", reply["error"], "the candidate answered with an error")
    cmd = reply.get("command")
    if not isinstance(cmd, Mapping):
        raise SceneError("output", cmd, "a step reply needs a command {u, s}")
    command = Command.from_dict(cmd)
    bounds = reply.get("bounds")
    if bounds is None:
        return command, None
    if not isinstance(bounds, Mapping) or any(k not in BOUND_NAMES for k in bounds):
        raise SceneError("bounds", bounds, f"expected a mapping over {', '.join(BOUND_NAMES)}")
    out: dict[str, float] = {}
    for k, v in bounds.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SceneError(f"bounds.{k}", v, "expected a finite number")
        out[k] = float(v)
    return command, out


class _VectorCandidate:
    """One parameter set of the candidate as a ``.step(scene, state)`` object for run_vectors."""

    def __init__(self, cand: Candidate, params: Params, counter: Callable[[], str]) -> None:
        self.cand = cand
        self.key = cand.register(params)
        self.counter = counter

    def step(self, scene: Scene | Mapping[str, Any], state: Any = None) -> tuple[Any, Any]:
        handle = state if isinstance(state, str) else self.counter()
        raw = scene.to_dict() if isinstance(scene, Scene) else dict(scene)
        reply = self.cand.exchange([{"op": "step", "params": self.key, "state": handle, "scene": raw}])[0]
        if isinstance(reply, CandidateFailure):
            raise reply
        if not isinstance(scene, Scene) and reply.get("status") == "invalid_input" and reply.get("field"):
            raise SceneError(str(reply["field"]), None, str(reply.get("reason", "invalid input")))
        return _output(reply), handle


class _Formulas:
    def __init__(self, cand: Candidate, params: Params) -> None:
        self.cand = cand
        self.key = cand.register(params)

    def _call(self, name: str, *args: float) -> float:
        req = {"op": "formula", "params": self.key, "formula": name, "args": list(args)}
        reply = self.cand.exchange([req])[0]
        if isinstance(reply, CandidateFailure):
            raise reply
        value = reply.get("value")
        return float(value) if isinstance(value, int | float) else math.nan

    def d_safe_m(self, v_ego_mps: float, v_obs_mps: float) -> float:
        return self._call("d_safe_m", v_ego_mps, v_obs_mps)

    def v_allow_mps(self, gap_m: float, v_obs_mps: float) -> float:
        return self._call("v_allow_mps", gap_m, v_obs_mps)


# --------------------------------------------------------------------------------------------
# The stream.


def hypothesis_scenes(seed: int, n: int) -> list[Scene]:
    """``n`` scenes drawn by the hypothesis strategy :func:`~nsguard_ref.testing.strategies.scenes`."""
    if n <= 0:
        return []
    try:
        from hypothesis import HealthCheck, Phase, given, settings
    except ImportError:  # hypothesis is a test dependency: without it the stream has none of these
        return []
    from hypothesis import seed as hseed

    from nsguard_ref.testing.strategies import scenes as scene_strategy

    out: list[Scene] = []

    @hseed(seed)
    @settings(
        max_examples=n,
        database=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
        deadline=None,
    )
    @given(scene_strategy(max_waypoints=8, max_detections=4, max_radar=4))
    def collect(sc: Scene) -> None:
        out.append(sc)

    collect()
    return out[:n]


@dataclass(frozen=True)
class Plan:
    """What the stream holds: seeded scenes, seeded episodes, scripted episodes, hypothesis scenes."""

    seed: int = 0
    scenes: int = 2000
    episodes: int = 60
    episode_steps: int = 24
    scripted: int = 12
    hypothesis: int = 50

    def items(self, hypo: Sequence[Scene]) -> Iterator[tuple[str, list[Scene]]]:
        """``(handle, scenes)`` per episode; a single scene is an episode of one step."""
        from nsguard_ref.testing.crosscheck import scripted_episodes

        for i, sc in enumerate(stream.scenes(self.seed, self.scenes)):
            yield f"s{i}", [sc]
        for i, sc in enumerate(hypo):
            yield f"h{i}", [sc]
        for i, ep in enumerate(stream.episodes(self.seed + 1, self.episodes, self.episode_steps)):
            yield f"e{i}", ep
        by: dict[str, list[Scene]] = {}
        for sc in scripted_episodes(self.scripted, self.episode_steps, seed=self.seed):
            by.setdefault(str(sc.episode), []).append(sc)
        for name, ep in by.items():
            yield f"x{name}", ep


@dataclass
class Shrunk:
    """A failure shrunk to a small replay: the scenes (the last one fails), its verdict, its file."""

    scenes: list[Scene]
    result: RecordResult
    original_steps: int
    original_size: int
    evaluations: int
    path: Path | None = None

    def to_json(self) -> str:
        payload: Any = (
            self.scenes[0].to_dict() if len(self.scenes) == 1 else [s.to_dict() for s in self.scenes]
        )
        return json.dumps(payload, indent=2, allow_nan=False)


@dataclass
class ProfileResult:
    """The stream under one profile: the check report of the candidate's trace, and the shrunk failure."""

    profile: str
    records: int
    protocol_failures: list[CandidateFailure]
    report: Report
    shrunk: Shrunk | None = None
    trace: Path | None = None

    @property
    def ok(self) -> bool:
        return self.report.summary.ok and not self.protocol_failures


@dataclass
class ConformReport:
    """Everything ``conform`` found: vectors, each profile's stream, the candidate's failures."""

    command: list[str]
    name: str
    vectors: ConformanceReport | None
    vector_error: str | None
    profiles: list[ProfileResult] = field(default_factory=list)
    restarts: int = 0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """No failed vector, no unsafe or invalid record, no candidate failure."""
        vec_ok = self.vector_error is None and (self.vectors is None or self.vectors.ok)
        return vec_ok and all(p.ok for p in self.profiles)

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1

    def flagged_rules(self) -> set[str]:
        """Every rule some verdict names (unsafe, bound_mismatch, conservative) or a failed vector's bound."""
        out: set[str] = set()
        for p in self.profiles:
            for rule, counts in p.report.summary.rule_table().items():
                if any(counts.values()):
                    out.add(rule)
        if self.vectors is not None:
            for f in self.vectors.failures:
                out |= _vector_failure_rules(f)
        return out

    def to_text(self) -> str:
        lines = [f"conform: {' '.join(self.command)} ({self.name}), protocol {PROTOCOL}"]
        if self.vector_error:
            lines.append(f"vectors: aborted: {self.vector_error}")
        elif self.vectors is not None:
            lines.extend(self.vectors.to_text().splitlines()[:12])
        for p in self.profiles:
            s = p.report.summary
            classes = ", ".join(
                f"{c} {s.classes[c]}"
                for c in ("agree", "conservative", "bound_mismatch", "unsafe", "invalid")
            )
            rules = {r: c for r, c in s.rule_table().items() if any(c.values())}
            lines.append(
                f"stream {p.profile}: {s.records} records in {s.episodes} episodes: {classes}; "
                f"exact boundary decisions {s.exact_count}"
            )
            for rule, counts in rules.items():
                parts = ", ".join(f"{k} {v}" for k, v in counts.items() if v)
                lines.append(f"  {rule}: {parts}")
            for f in p.protocol_failures[:5]:
                lines.append(f"  candidate {f.kind}: {f.detail}")
            if len(p.protocol_failures) > 5:
                lines.append(f"  ... {len(p.protocol_failures) - 5} more candidate failures")
            if p.shrunk is not None:
                sh = p.shrunk
                r = sh.result
                lines.append(
                    f"  shrunk {r.cls} ({', '.join(r.named_rules) or 'no rule'}): "
                    f"{sh.original_steps} step(s), "
                    f"{sh.original_size} objects -> {len(sh.scenes)} step(s), "
                    f"{sum(_size(s) for s in sh.scenes)} objects in {sh.evaluations} runs; candidate "
                    f"{r.candidate}, reference {r.expected}"
                    + (f"; replay: nsguard-ref guard {sh.path}" if sh.path else "")
                )
                lines.extend(
                    "    " + ln
                    for ln in json.dumps([s.to_dict() for s in sh.scenes][-1], allow_nan=False).splitlines()
                )
        verdict = "PASS" if self.ok else "FAIL"
        lines.append(f"{verdict}: exit {self.exit_code} ({self.seconds:.1f} s, {self.restarts} restarts)")
        return "\n".join(lines)


def _vector_failure_rules(f: Any) -> set[str]:
    """The rules a failed vector points at: a wrong bound's rule; for a wrong command, the rule of
    the command axis that differs when only one rule constrains that axis (s: R5)."""
    rule_of = {r.bound: r.rule for r in TABLE.rows}
    if f.what.startswith("bound "):
        return {rule_of.get(f.what.split()[1], f.what)}
    if f.what == "command" and isinstance(f.expected, Mapping) and isinstance(f.got, Mapping):
        out: set[str] = set()
        for axis, name in enumerate(("u", "s")):
            if f.expected.get(name) != f.got.get(name):
                rules = {
                    row.rule for row, d in zip(TABLE.rows, TABLE.D, strict=True) if float(d[axis]) != 0.0
                }
                if len(rules) == 1:
                    out |= rules
        return out
    return set()


def _size(sc: Scene) -> int:
    return len(sc.detections) + len(sc.radar) + len(sc.waypoints) + (sc.traffic_light is not None)


def _stamp(sc: Scene, handle: str, step: int) -> Scene:
    return replace(sc, episode=handle, step=step)


def _run_stream(
    cand: Candidate, params: Params, plan: Plan, hypo: Sequence[Scene], trace: Path
) -> tuple[int, list[CandidateFailure]]:
    """Send the plan's scenes, write the answers as a trace; the number of records and the failures."""
    key = cand.register(params)
    failures: list[CandidateFailure] = []
    records = 0
    batch: list[tuple[Scene, dict[str, Any]]] = []
    with trace.open("w", encoding="utf-8") as fh:

        def flush() -> None:
            nonlocal records
            replies = cand.exchange([req for _, req in batch])
            for (sc, _), rep in zip(batch, replies, strict=True):
                if isinstance(rep, CandidateFailure):
                    failures.append(rep)
                    continue
                try:
                    command, bounds = _output(rep)
                except SceneError as exc:
                    failures.append(
                        CandidateFailure("malformed", f"{exc.field}: {exc.reason}", {"scene": sc.to_dict()})
                    )
                    continue
                rec: dict[str, Any] = {"scene": sc.to_dict(), "output": command.to_dict()}
                if bounds:
                    rec["bounds"] = bounds
                fh.write(json.dumps(rec, allow_nan=False) + "\n")
                records += 1
            batch.clear()

        for handle, scenes in plan.items(hypo):
            for step, sc in enumerate(scenes):
                stamped = _stamp(sc, handle, step)
                batch.append(
                    (stamped, {"op": "step", "params": key, "state": handle, "scene": stamped.to_dict()})
                )
                if len(batch) >= BATCH:
                    flush()
        if batch:
            flush()
    return records, failures


# --------------------------------------------------------------------------------------------
# Shrinking.


def _verdict(
    cand: Candidate, params: Params, scenes: Sequence[Scene], tol: float, counter: Callable[[], str]
) -> RecordResult | None:
    """The verdict on the last scene of ``scenes``, run in order from an empty state (both sides)."""
    from nsguard_ref.testing.crosscheck import crosscheck

    vc = _VectorCandidate(cand, params, counter)
    handle = counter()
    stamped = [_stamp(s, handle, i) for i, s in enumerate(scenes)]

    class _Seq:
        def step(self, scene: Scene, state: Any = None) -> tuple[Any, Any]:
            return vc.step(scene, handle)

    try:
        report = crosscheck(_Seq(), stamped, params=params, tol=tol)
    except CandidateFailure:
        return None
    return report.results[-1]


def _same_failure(r: RecordResult | None, target: RecordResult) -> bool:
    if r is None or r.cls != target.cls:
        return False
    want = set(target.named_rules)
    return not want or bool(want & set(r.named_rules))


def _simpler_numbers(x: float) -> list[float]:
    out = []
    for cand in (0.0, float(round(x)), round(x, 1), round(x, 2)):
        if cand != x and cand not in out:
            out.append(cand)
    return out


def _variants(sc: Scene) -> Iterator[Scene]:
    """Smaller or simpler versions of one scene, simplest changes first."""
    for i in range(len(sc.detections)):
        yield replace(sc, detections=sc.detections[:i] + sc.detections[i + 1 :])
    for i in range(len(sc.radar)):
        yield replace(sc, radar=sc.radar[:i] + sc.radar[i + 1 :])
    if sc.traffic_light is not None:
        yield replace(sc, traffic_light=None)
    if sc.speed_limit_mps is not None:
        yield replace(sc, speed_limit_mps=None)
    if sc.ego.wheelbase_m is not None:
        yield replace(sc, ego=Ego(sc.ego.speed_mps))
    for i in range(len(sc.waypoints)):
        if len(sc.waypoints) > 1:
            yield replace(sc, waypoints=sc.waypoints[:i] + sc.waypoints[i + 1 :])
    for i, d in enumerate(sc.detections):
        if d.vx_mps is not None:
            yield replace(
                sc,
                detections=(
                    *sc.detections[:i],
                    replace(d, vx_mps=None, vy_mps=None),
                    *sc.detections[i + 1 :],
                ),
            )
    if sc.traffic_light is not None:
        tl = sc.traffic_light
        for c in (
            TrafficLight(tl.state, tl.stop_line_m),
            TrafficLight(tl.state, tl.stop_line_m, confidence_bev=tl.confidence_bev),
        ):
            if c != tl:
                yield replace(sc, traffic_light=c)
    # numbers: every float field toward 0 and fewer digits
    for x in _simpler_numbers(sc.ego.speed_mps):
        if x >= 0.0:
            yield replace(sc, ego=Ego(x, sc.ego.wheelbase_m))
    for x in _simpler_numbers(sc.proposal.u):
        yield replace(sc, proposal=Command(x, sc.proposal.s))
    for x in _simpler_numbers(sc.proposal.s):
        yield replace(sc, proposal=Command(sc.proposal.u, x))
    for i, (wx, wy) in enumerate(sc.waypoints):
        for x in _simpler_numbers(wx):
            yield replace(sc, waypoints=(*sc.waypoints[:i], (x, wy), *sc.waypoints[i + 1 :]))
        for y in _simpler_numbers(wy):
            yield replace(sc, waypoints=(*sc.waypoints[:i], (wx, y), *sc.waypoints[i + 1 :]))
    for i, d in enumerate(sc.detections):
        for name in ("x_m", "y_m", "length_m", "width_m", "confidence", "vx_mps", "vy_mps"):
            value = getattr(d, name)
            if value is None:
                continue
            for x in _simpler_numbers(value):
                changes: dict[str, Any] = {name: x}
                try:
                    nd = replace(d, **changes)
                except SceneError:
                    continue
                yield replace(sc, detections=(*sc.detections[:i], nd, *sc.detections[i + 1 :]))
    for i, r in enumerate(sc.radar):
        for name in ("x_m", "y_m", "radial_velocity_mps"):
            for x in _simpler_numbers(getattr(r, name)):
                yield replace(sc, radar=(*sc.radar[:i], replace(r, **{name: x}), *sc.radar[i + 1 :]))
    if sc.traffic_light is not None:
        for x in _simpler_numbers(sc.traffic_light.stop_line_m):
            yield replace(sc, traffic_light=replace(sc.traffic_light, stop_line_m=x))


def shrink(
    cand: Candidate,
    params: Params,
    scenes: Sequence[Scene],
    target: RecordResult,
    *,
    tol: float = DEFAULT_TOL,
    budget: int = 400,
) -> Shrunk:
    """Greedy shrinking of a failing replay (the last scene fails) while the failure stays the same.

    Same failure: the last scene's verdict has the target's class and names one of its rules.
    Steps, each kept when the failure stays: drop earlier scenes of the episode; in every scene,
    drop detections, radar returns, the light, the limit, the wheelbase, waypoints and reported
    velocities; then move every number to 0 or to fewer digits. Repeats until nothing changes or
    ``budget`` candidate runs are spent.
    """
    counter = _Counter("shrink")
    current = list(scenes)
    runs = 0
    result = target

    def holds(trial: list[Scene]) -> bool:
        nonlocal runs, result
        runs += 1
        r = _verdict(cand, params, trial, tol, counter)
        if _same_failure(r, target):
            assert r is not None
            result = r
            return True
        return False

    changed = True
    while changed and runs < budget:
        changed = False
        i = 0
        while i < len(current) - 1 and runs < budget:  # earlier steps of the episode
            trial = current[:i] + current[i + 1 :]
            if holds(trial):
                current, changed = trial, True
            else:
                i += 1
        for k in range(len(current)):
            progress = True
            while progress and runs < budget:
                progress = False
                for variant in _variants(current[k]):
                    if runs >= budget:
                        break
                    trial = [*current[:k], variant, *current[k + 1 :]]
                    if holds(trial):
                        current, changed, progress = trial, True, True
                        break
    return Shrunk(current, result, len(scenes), sum(_size(s) for s in scenes), runs)


class _Counter:
    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.n = 0

    def __call__(self) -> str:
        self.n += 1
        return f"{self.prefix}{self.n}"


def _replay_window(trace: Path, target: RecordResult) -> list[Scene]:
    """The scenes of the target's episode from its replay start to it, read back from the trace."""
    start = target.replay_from if target.replay_from is not None else target.line
    out: list[Scene] = []
    with trace.open("r", encoding="utf-8") as fh:
        for n, line in enumerate(fh, start=1):
            if n < start:
                continue
            if n > target.line:
                break
            sc = Scene.from_dict(json.loads(line)["scene"])
            if sc.episode == target.episode:
                out.append(sc)
    return out


def _target(report: Report) -> RecordResult | None:
    """The worst case of the most severe class present (an invalid record has nothing to shrink)."""
    s = report.summary
    for cls in SEVERITY[1:]:
        worst = s.worst_cases(cls)
        if worst:
            return worst[0]
    return None


# --------------------------------------------------------------------------------------------
# The run.


def conform(
    argv: Sequence[str],
    *,
    profiles: Sequence[str] = PROFILES,
    plan: Plan | None = None,
    tol: float = DEFAULT_TOL,
    vectors: bool = True,
    timeout_s: float = 10.0,
    out_dir: str | Path | None = None,
    shrink_budget: int = 400,
    keep_traces: bool = False,
    progress: Callable[[str], None] | None = None,
) -> ConformReport:
    """Certify the candidate ``argv``: vectors, then each profile's stream, then shrinking.

    Parameters
    ----------
    argv
        The candidate's command line.
    profiles
        Profiles the stream runs under (the vectors carry their own).
    plan
        How many seeded scenes, episodes and hypothesis scenes per profile (:class:`Plan`).
    tol
        The classification tolerance (``check --tol``).
    vectors
        Run the conformance vectors first.
    timeout_s
        Longest wait for one reply.
    out_dir
        Where the shrunk replays (and, with ``keep_traces``, the traces) are written; a temporary
        folder when ``None`` (then the replay files are not kept).
    """
    t0 = time.perf_counter()
    plan = plan if plan is not None else Plan()
    say = progress or (lambda _msg: None)
    cand = Candidate(argv, timeout_s=timeout_s)
    cand.start()
    tmp = tempfile.TemporaryDirectory(prefix="nsguard-conform-")
    folder = Path(out_dir) if out_dir is not None else Path(tmp.name)
    folder.mkdir(parents=True, exist_ok=True)
    report = ConformReport(list(argv), cand.name, None, None)
    try:
        if vectors:
            say("vectors")
            counter = _Counter("v")
            try:
                report.vectors = run_vectors(
                    lambda p: _VectorCandidate(cand, p, counter),
                    tol=CONFORMANCE_TOL,
                    formulas=(lambda p: _Formulas(cand, p)) if "formula" in cand.ops else None,
                )
            except CandidateFailure as exc:
                report.vector_error = str(exc)
        hypo = hypothesis_scenes(plan.seed, plan.hypothesis)
        for profile in profiles:
            params = load_params(profile)
            say(f"stream {profile}")
            trace = folder / f"conform-{profile}.jsonl"
            records, failures = _run_stream(cand, params, plan, hypo, trace)
            say(f"check {profile} ({records} records)")
            try:
                checked = check_trace(trace, params=params, tol=tol, engine="fast", top=5)
            except NsguardError as exc:  # the fast engine is not certified here: the reference decides
                if "not certified" not in str(exc):
                    raise
                say(f"check {profile}: fast engine not certified, using the reference engine")
                checked = check_trace(trace, params=params, tol=tol, engine="reference", top=5)
            result = ProfileResult(profile, records, failures, checked, trace=trace if keep_traces else None)
            target = _target(checked)
            if target is not None:
                say(f"shrink {profile}")
                window = _replay_window(trace, target)
                if window:
                    sh = shrink(cand, params, window, target, tol=tol, budget=shrink_budget)
                    if out_dir is not None:
                        sh.path = folder / f"conform-shrunk-{profile}.json"
                        sh.path.write_text(sh.to_json() + "\n", encoding="utf-8")
                    result.shrunk = sh
            if not keep_traces:
                trace.unlink(missing_ok=True)
            report.profiles.append(result)
    finally:
        report.restarts = cand.restarts
        cand.close()
        tmp.cleanup()
    report.seconds = time.perf_counter() - t0
    return report


def replay(
    argv: Sequence[str], path: str | Path, *, profile: str = "paper", tol: float = DEFAULT_TOL
) -> RecordResult | None:
    """Run the candidate and the reference on a replay file (one scene or a list); the last verdict."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    scenes = [Scene.from_dict(d) for d in (data if isinstance(data, list) else [data])]
    with Candidate(argv) as cand:
        return _verdict(cand, load_params(profile), scenes, tol, _Counter("r"))
