"""``nsguard-ref`` command line: one module per subcommand, registered in :data:`COMMANDS`.

Each module exposes ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int`` (the
exit code). Errors of the project's own kinds (:class:`~nsguard_ref.errors.NsguardError`: a bad
option is a :class:`~nsguard_ref.errors.UsageError`) and a file that cannot be opened or written
(:class:`OSError`, named with its path) are printed as one line naming the problem, with exit
code 2; they never surface as a traceback. Any other exception (a bare ``ValueError`` included)
is a bug and surfaces as one.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import importlib.util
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
    "codegen",
    "bench",
    "docs",
    "sim",
)
"""Subcommand modules under :mod:`nsguard_ref.cli`, in the order ``--help`` lists them."""


def summary(name: str) -> str:
    """Subcommand ``name``'s one-line help: its module's ``HELP``, read from the module's source
    without importing it (so ``nsguard-ref --help`` imports no solver, sympy or cvxpy; a command's
    module is imported only when that command runs). A module whose ``HELP`` is not a literal is
    imported."""
    spec = importlib.util.find_spec(f"nsguard_ref.cli.{name}")
    origin = None if spec is None else spec.origin
    if origin is not None and origin.endswith(".py"):
        with open(origin, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), origin)
        for node in tree.body:
            if (
                isinstance(node, ast.Assign)
                and any(isinstance(t, ast.Name) and t.id == "HELP" for t in node.targets)
            ):
                try:
                    value = ast.literal_eval(node.value)
                except ValueError:
                    break
                if isinstance(value, str):
                    return value
    help_text: str = _module(name).HELP
    return help_text


def _module(name: str) -> ModuleType:
    return importlib.import_module(f"nsguard_ref.cli.{name}")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser; with ``command``, only that subcommand's module is imported
    (the others are listed by their summaries)."""
    parser = argparse.ArgumentParser(
        prog="nsguard-ref",
        description="Reference implementation of the neuro-symbolic safety guard.",
    )
    parser.add_argument("--version", action="version", version=f"nsguard-ref {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        if command is None or name == command:
            mod = _module(name)
            p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run)
        else:
            sub.add_parser(name, help=summary(name))
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (the first word that is one), if any."""
    for word in argv:
        if word in COMMANDS:
            return word
        if not word.startswith("-"):
            return None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nsguard-ref`` console script."""
    words = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(_command_of(words) or "").parse_args(words)
    try:
        code: int = args._run(args)
    except NsguardError as exc:
        print(f"nsguard-ref {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"nsguard-ref {args.command}: error: {os_error_text(exc)}", file=sys.stderr)
        return 2
    return code


def os_error_text(exc: OSError) -> str:
    """One line for a file that could not be opened, read or written, naming its path (and the
    second path of a rename or link)."""
    if exc.filename is None:
        return str(exc)
    where = str(exc.filename) + ("" if exc.filename2 is None else f" -> {exc.filename2}")
    return f"{where}: {exc.strerror or type(exc).__name__}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
