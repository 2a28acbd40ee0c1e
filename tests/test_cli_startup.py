"""``nsguard-ref --help`` imports no subcommand (no sympy, cvxpy or z3); each summary is its HELP."""

from __future__ import annotations

import importlib
import subprocess
import sys

from nsguard_ref.cli import COMMANDS, summary

HEAVY = ("sympy", "cvxpy", "z3", "scipy", "matplotlib", "nsguard_ref.guard", "nsguard_ref.cli.check")


def _imported(argv: list[str]) -> tuple[set[str], str]:
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "nsguard_ref", *argv],
        capture_output=True,
        text=True,
        check=False,
    )
    names = {
        line.split("|")[-1].strip()
        for line in proc.stderr.splitlines()
        if line.startswith("import time:") and "|" in line
    }
    return names, proc.stdout


def test_top_level_help_lists_every_command_without_importing_any() -> None:
    names, out = _imported(["--help"])
    for cmd in COMMANDS:
        assert cmd in out
    assert not {n for n in names if n.split(".")[0] in HEAVY or n in HEAVY}


def test_a_command_imports_only_its_own_module() -> None:
    names, out = _imported(["guard", "--help"])
    assert "usage: nsguard-ref guard" in out and "--profile" in out
    assert not {f"nsguard_ref.cli.{c}" for c in ("check", "prove", "bench", "conform", "sim")} & names


def test_each_summary_is_the_modules_own_help() -> None:
    for cmd in COMMANDS:
        assert summary(cmd) == importlib.import_module(f"nsguard_ref.cli.{cmd}").HELP
