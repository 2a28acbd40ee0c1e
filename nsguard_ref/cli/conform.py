"""``nsguard-ref conform [OPTIONS] -- CMD [ARGS...]``: certify a guard written in any language.

The candidate speaks the line protocol of ``spec/conform.schema.json`` on stdin/stdout
(``docs/conform-protocol.md``). conform runs every conformance vector through it, then a seeded
stream of scenes and episodes under each profile, classifies its answers exactly as
``nsguard-ref check`` does, shrinks the worst failure to a small replayable scene, and exits 1 on
any failed vector, unsafe or invalid record, or candidate crash/timeout/malformed reply.

``--replay FILE`` runs the candidate and the reference on one shrunk replay instead.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nsguard_ref.cli.common import at_least, tolerance
from nsguard_ref.conform import Plan, conform, replay
from nsguard_ref.errors import SceneError, UsageError
from nsguard_ref.jsonio import read_json_file
from nsguard_ref.oracle import DEFAULT_TOL
from nsguard_ref.params import PROFILES

NAME = "conform"
HELP = "certify a guard in any language over the line protocol: vectors, a seeded stream, shrinking"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("cmd", nargs=argparse.REMAINDER, help="-- the candidate's command line")
    parser.add_argument(
        "--profile",
        action="append",
        choices=PROFILES,
        default=None,
        help="profile of the stream (repeatable; default: every profile)",
    )
    for option, low, default, what in (
        ("--examples", 0, 2000, "seeded scenes per profile"),
        ("--episodes", 0, 60, "seeded episodes per profile"),
        ("--steps", 1, 24, "steps per episode"),
        ("--hypothesis", 0, 50, "scenes drawn by the hypothesis strategies"),
    ):
        parser.add_argument(option, type=at_least(option, low), default=default, metavar="N", help=what)
    parser.add_argument("--seed", type=int, default=0, help="seed of the stream")
    parser.add_argument(
        "--tol", type=tolerance("--tol"), default=DEFAULT_TOL, help="classification tolerance (as check)"
    )
    parser.add_argument(
        "--timeout", type=tolerance("--timeout"), default=10.0, metavar="S", help="longest wait for one reply"
    )
    parser.add_argument("--no-vectors", action="store_true", help="skip the conformance vectors")
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="write shrunk replays (and traces) here"
    )
    parser.add_argument("--keep-traces", action="store_true", help="keep each profile's trace in --out")
    parser.add_argument(
        "--replay", type=Path, default=None, metavar="FILE", help="replay one shrunk scene file"
    )
    parser.add_argument("--replay-profile", choices=PROFILES, default="paper", help="profile of --replay")


def run(args: argparse.Namespace) -> int:
    cmd = list(args.cmd)
    if cmd and cmd[0] == "--":
        cmd = cmd[1:]
    if not cmd:
        raise UsageError("give the candidate's command after --")
    if args.replay is not None:
        try:
            read_json_file(args.replay)  # the package's strict reader names what is wrong
        except SceneError as exc:
            raise UsageError(f"--replay: {args.replay}: {exc}") from None
        r = replay(cmd, args.replay, profile=args.replay_profile, tol=args.tol)
        if r is None:
            print("replay: the candidate failed (crash, timeout or malformed reply)")
            return 1
        print(
            f"replay {args.replay}: {r.cls} (rules {', '.join(r.named_rules) or '-'}): "
            f"candidate {r.candidate}, reference {r.expected}, bounds {dict(r.expected_bounds or {})}"
        )
        return 0 if r.cls in ("agree", "conservative", "bound_mismatch") else 1
    plan = Plan(
        args.seed, args.examples, args.episodes, args.steps, max(1, args.episodes // 5), args.hypothesis
    )
    report = conform(
        cmd,
        profiles=args.profile or PROFILES,
        plan=plan,
        tol=args.tol,
        vectors=not args.no_vectors,
        timeout_s=args.timeout,
        out_dir=args.out,
        keep_traces=args.keep_traces,
        progress=lambda msg: print(f"... {msg}", file=sys.stderr),
    )
    print(report.to_text())
    return report.exit_code
