"""The candidate process and the protocol ``nsguard-ref/conform/v1`` (``spec/conform.schema.json``).

:class:`Candidate` starts the executable, registers parameter sets, sends requests in pipelined
batches and restarts it after a crash, a timeout or a broken reply (:class:`CandidateFailure`).
:func:`step_output` reads a step reply as a guard output; :class:`VectorCandidate` and
:class:`FormulaCandidate` present the candidate to the vector runner.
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
from collections.abc import Callable, Mapping, Sequence
from typing import IO, Any, Final

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import NsguardError, SceneError
from nsguard_ref.params import Params
from nsguard_ref.scene import Command, Scene

PROTOCOL: Final = "nsguard-ref/conform/v1"
"""The protocol name a candidate must answer ``hello`` with."""


BATCH: Final = 512
"""Requests written before their replies are read (pipelining)."""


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


def step_output(reply: Mapping[str, Any]) -> tuple[Command, dict[str, float] | None]:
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


class VectorCandidate:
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
        return step_output(reply), handle


class FormulaCandidate:
    """One parameter set of the candidate as the ``formulas`` object run_vectors checks (``op: formula``)."""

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


class HandleCounter:
    """Fresh state handles ``<prefix>1``, ``<prefix>2``, ... (one per episode sent)."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.n = 0

    def __call__(self) -> str:
        self.n += 1
        return f"{self.prefix}{self.n}"
