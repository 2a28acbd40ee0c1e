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

The package: :mod:`~nsguard_ref.conform.candidate` (the process and the protocol),
:mod:`~nsguard_ref.conform.plan` (what is streamed, written as a trace),
:mod:`~nsguard_ref.conform.shrink` (shrinking a failure), :mod:`~nsguard_ref.conform.report`
(the results); this module runs them (:func:`conform`, :func:`replay`).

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

import json
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from nsguard_ref.conform.candidate import (
    PROTOCOL,
    Candidate,
    CandidateFailure,
    FormulaCandidate,
    HandleCounter,
    VectorCandidate,
)
from nsguard_ref.conform.plan import Plan, hypothesis_scenes, run_stream
from nsguard_ref.conform.report import ConformReport, ProfileResult, Shrunk
from nsguard_ref.conform.shrink import replay_window, shrink, shrink_target, verdict_on
from nsguard_ref.errors import NsguardError
from nsguard_ref.oracle import DEFAULT_TOL, RecordResult, check_trace
from nsguard_ref.params import PROFILES, load_params
from nsguard_ref.scene import Scene
from nsguard_ref.vectors import CONFORMANCE_TOL, run_vectors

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
            counter = HandleCounter("v")
            try:
                report.vectors = run_vectors(
                    lambda p: VectorCandidate(cand, p, counter),
                    tol=CONFORMANCE_TOL,
                    formulas=(lambda p: FormulaCandidate(cand, p)) if "formula" in cand.ops else None,
                )
            except CandidateFailure as exc:
                report.vector_error = str(exc)
        hypo = hypothesis_scenes(plan.seed, plan.hypothesis)
        for profile in profiles:
            params = load_params(profile)
            say(f"stream {profile}")
            trace = folder / f"conform-{profile}.jsonl"
            records, failures = run_stream(cand, params, plan, hypo, trace)
            say(f"check {profile} ({records} records)")
            try:
                checked = check_trace(trace, params=params, tol=tol, engine="fast", top=5)
            except NsguardError as exc:  # the fast engine is not certified here: the reference decides
                if "not certified" not in str(exc):
                    raise
                say(f"check {profile}: fast engine not certified, using the reference engine")
                checked = check_trace(trace, params=params, tol=tol, engine="reference", top=5)
            result = ProfileResult(profile, records, failures, checked, trace=trace if keep_traces else None)
            target = shrink_target(checked)
            if target is not None:
                say(f"shrink {profile}")
                window = replay_window(trace, target)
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
        return verdict_on(cand, load_params(profile), scenes, tol, HandleCounter("r"))
