"""cvc5 in a child process, under a deterministic resource budget per query.

:class:`Cvc5` parses one SMT-LIB2 query at a time in a worker process and answers with an
:class:`Answer`; the budget is cvc5's ``rlimit-per`` (:data:`RLIMIT_PER`), never wall time, and
the worker's start-up is outside it. :mod:`~nsguard_ref.obligations.second_solver` decides which
exports to check and compares the verdicts with z3's.
"""

from __future__ import annotations

import multiprocessing
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

from nsguard_ref.errors import NsguardError

__all__ = ["CVC5_LOGICS", "RLIMIT_PER", "SAFETY_NET_S", "Answer", "Cvc5", "SecondSolverError", "import_cvc5"]


class SecondSolverError(NsguardError):
    """The second solver is missing or rejected an exported query."""


def import_cvc5() -> Any:
    """The ``cvc5`` module; :class:`SecondSolverError` (naming the package) when it is not installed."""
    try:
        import cvc5
    except ImportError as exc:  # pragma: no cover - exercised only without the optional package
        raise SecondSolverError("the second solver needs the PyPI package cvc5 (pip install cvc5)") from exc
    return cvc5


RLIMIT_PER: Mapping[str, int] = {"ALL": 1_000_000, "QF_NRA": 50_000}
"""cvc5's logics, in order, and the resource budget of each per query (``rlimit-per``, in cvc5's
resource units): ALL (incremental linearisation) decides most queries, QF_NRA (the complete
coverings procedure) some of the rest.

Chosen by measurement (the cvc5 table of ``docs/proofs.md`` lists the units each decided export
used): the largest count that decides a full query is 262,911 in ALL
(``r1.v_allow_monotone_gap@rss``) and 21,992 in QF_NRA (``sampled.full_brake_invariant``, which
ALL does not decide): about 4x and 2x those. Coverings spends units slowly (as few as 1,500 a
second on the projection queries), hence its smaller budget. Deterministic: the same query gets
the same verdict however loaded the machine is."""

CVC5_LOGICS = tuple(RLIMIT_PER)

SAFETY_NET_S = 20.0
"""Wall-clock net for a phase in which cvc5 checks no resource limit (its coverings procedure can
run on without spending units; seen on tight.no_needless_braking.r1): the worker is stopped and the
answer is ``stopped``, never a verdict and never agreement. No decided export comes near it (the
largest takes about 4 s on a loaded machine)."""

_START_S = 300.0
"""How long a fresh cvc5 worker may take to start (importing the package), outside any budget."""


@dataclass(frozen=True)
class Answer:
    """cvc5 on one query: ``"sat" | "unsat" | "unknown" | "stopped" | "error"``, the resource
    units it used (the last logic tried) and a detail (cvc5's reason for unknown)."""

    verdict: str
    units: int = 0
    detail: str = ""


def _cvc5_once(text: str, logic: str, rlimit: int) -> Answer:
    cvc5 = import_cvc5()
    tm = cvc5.TermManager()
    solver = cvc5.Solver(tm)
    solver.setOption("rlimit-per", str(rlimit))
    sm = cvc5.SymbolManager(tm)
    parser = cvc5.InputParser(solver, sm)
    parser.setStringInput(cvc5.InputLanguage.SMT_LIB_2_6, text.replace(_LOGIC, f"(set-logic {logic})"), "q")
    verdict: str | None = None
    try:
        while True:
            cmd = parser.nextCommand()
            if cmd.isNull():
                break
            out = cmd.invoke(solver, sm)
            if cmd.getCommandName() == "check-sat":
                verdict = out.strip()
    except RuntimeError as exc:
        return Answer("error", 0, str(exc))
    units = int(solver.getStatistics().get(True, True)["resource::resourceUnitsUsed"]["value"])
    if verdict is None:
        return Answer("error", units, "the query has no (check-sat)")
    if verdict in ("sat", "unsat"):
        return Answer(verdict, units, logic)
    match = re.match(r"unknown(.*)", verdict)
    return Answer("unknown", units, f"{logic}: " + (match.group(1).strip(" ()") if match else verdict))


def _die_with_parent() -> None:  # pragma: no cover - runs in the child process
    """Ask the kernel to end this worker when its parent ends (Linux ``PR_SET_PDEATHSIG``): a
    worker busy inside cvc5 never reads its pipe, so it could not notice the parent is gone."""
    if sys.platform != "linux":
        return
    import ctypes
    import signal

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1
    except OSError:
        return


def _cvc5_worker(conn: Connection) -> None:  # pragma: no cover - runs in the child process
    _die_with_parent()
    import_cvc5()
    conn.send(("ready", ""))  # start-up (imports) is not part of any query's budget
    while True:
        job = conn.recv()
        if job is None:
            return
        text, budgets = job
        notes: list[str] = []
        answer = Answer("unknown")
        for logic, rlimit in budgets:
            answer = _cvc5_once(text, logic, rlimit)
            if answer.verdict in ("sat", "unsat", "error"):
                break
            notes.append(answer.detail)
        if answer.verdict in ("sat", "unsat", "error"):
            conn.send(answer)
        else:
            conn.send(Answer("unknown", answer.units, "; ".join(notes)))


_LOGIC = "(set-logic ALL)"


class Cvc5:
    """cvc5 in a child process, with a resource budget per query (:data:`RLIMIT_PER`).

    The verdict is decided by cvc5's resource limit alone. The child exists so that a query on
    which cvc5 checks no limit can still be stopped: after :data:`SAFETY_NET_S` the parent ends it
    (answer ``stopped``, not a verdict) and starts a fresh one for the next query.
    """

    def __init__(self, rlimit: Mapping[str, int] = RLIMIT_PER, safety_net_s: float = SAFETY_NET_S) -> None:
        import_cvc5()
        for logic, n in rlimit.items():
            if not isinstance(n, int) or n < 1:
                raise SecondSolverError(
                    f"rlimit[{logic!r}] must be a positive number of resource units, got {n!r}"
                )
        self.budgets = tuple(rlimit.items())
        self.safety_net_s = safety_net_s
        self._ctx = multiprocessing.get_context("spawn")
        self._proc: BaseProcess | None = None
        self._conn: Connection | None = None

    worker: Callable[[Connection], None] = staticmethod(_cvc5_worker)
    """The child process's function (given its end of the pipe)."""

    def _start(self) -> Connection:
        parent, child = self._ctx.Pipe()
        self._proc = self._ctx.Process(target=self.worker, args=(child,), daemon=True)
        self._proc.start()
        child.close()  # the child's end lives in the child only: its exit is seen as end of file
        self._conn = parent
        try:
            ready = parent.poll(_START_S) and parent.recv() == ("ready", "")
        except (EOFError, OSError):
            ready = False
        if not ready:
            code = self._exit_code()
            self.close(force=True)
            if code is not None:
                raise SecondSolverError(f"the cvc5 worker exited with code {code} before it was ready")
            raise SecondSolverError(f"the cvc5 worker did not start within {_START_S:g} s")
        return parent

    def _exit_code(self) -> int | None:
        """The worker's exit code once it has ended (waiting briefly for it), else ``None``."""
        if self._proc is None:
            return None
        self._proc.join(2.0)
        return self._proc.exitcode

    def check(
        self, text: str, rlimit: Mapping[str, int] | None = None, safety_net_s: float | None = None
    ) -> Answer:
        """cvc5's answer on one exported query (see :class:`Answer`); ``rlimit`` overrides the
        budgets for this query, ``safety_net_s`` the hang net of each logic.

        The logics are tried in order, each under its own budget; a logic that runs past the
        hang net without a verdict is stopped (its worker replaced) and the next one is tried. The
        answer is the first verdict, else ``unknown`` (or ``stopped`` when every logic was)."""
        net = self.safety_net_s if safety_net_s is None else safety_net_s
        budgets = self.budgets if rlimit is None else tuple(rlimit.items())
        notes: list[str] = []
        units, answered = 0, False
        for logic, n in budgets:
            conn = self._conn if self._conn is not None else self._start()
            try:
                conn.send((text, ((logic, n),)))
            except OSError:  # the worker ended since the last query: a fresh one takes it
                self.close(force=True)
                conn = self._start()
                conn.send((text, ((logic, n),)))
            if conn.poll(net):
                try:
                    answer: Answer = conn.recv()
                except (EOFError, OSError):
                    code = self._exit_code()
                    self.close(force=True)
                    notes.append(f"{logic}: the cvc5 worker died (exit code {code}) (stopped)")
                    continue
                if answer.verdict in ("sat", "unsat", "error"):
                    return answer
                units, answered = answer.units, True
                notes.append(answer.detail)
            else:
                self.close(force=True)
                notes.append(f"{logic}: ran past its resource limit for {net:g} s (stopped)")
        return Answer("unknown" if answered else "stopped", units, "; ".join(notes))

    def close(self, force: bool = False) -> None:
        if self._proc is not None:
            if not force and self._conn is not None:
                self._conn.send(None)
                self._proc.join(2.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(2.0)
        self._proc, self._conn = None, None

    def __enter__(self) -> Cvc5:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
