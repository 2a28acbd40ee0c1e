"""``nsguard-ref`` command line: one module per subcommand, registered in :data:`COMMANDS`.

Each module exposes ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int`` (the
exit code). Errors of the project's own kinds are printed as one line naming the problem, with
exit code 2; they never surface as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType

from nsguard_ref import __version__
from nsguard_ref.errors import NsguardError

COMMANDS: tuple[str, ...] = (
    "verify",
    "selfcheck",
    "guard",
    "plot",
    "prove",
    "check",
    "vectors",
    "conform",
    "cgen",
    "bench",
    "docs",
    "sim",
)
"""Subcommand modules under :mod:`nsguard_ref.cli`, in the order ``--help`` lists them."""


def _modules() -> list[ModuleType]:
    return [importlib.import_module(f"nsguard_ref.cli.{name}") for name in COMMANDS]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nsguard-ref",
        description="Reference implementation of the neuro-symbolic safety guard.",
    )
    parser.add_argument("--version", action="version", version=f"nsguard-ref {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in _modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nsguard-ref`` console script."""
    args = build_parser().parse_args(argv)
    try:
        code: int = args._run(args)
    except NsguardError as exc:
        print(f"nsguard-ref {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"nsguard-ref {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
