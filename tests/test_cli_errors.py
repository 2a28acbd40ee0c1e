"""Errors: every exception class of the package is a project error, and the command line turns
exactly those (and unreadable files) into one line with exit code 2 — anything else is a bug and
surfaces as a traceback."""

from __future__ import annotations

import ast
import builtins
import re
from pathlib import Path

import pytest

import nsguard_ref
from nsguard_ref.cli import main, os_error_text
from nsguard_ref.errors import NsguardError, UsageError
from nsguard_ref.external import drivers, perception

PACKAGE = Path(nsguard_ref.__file__).resolve().parent
TRACE = PACKAGE.parent / "examples" / "traces" / "departures.jsonl"

NOT_PROJECT_ERRORS = {
    "Undecided": "lower/enclosure.py: the retry signal of the enclosure arithmetic, caught by its "
    "retry loop (at_most; lower.exact.enclose turns it into an ExactLoweringError)",
    "StreamBroken": "oracle/checker.py: carries a partial summary from the check loop to "
    "check_trace, which always catches it and reports the break",
    "_Stop": "cli/prove.py: ends a --fail-fast run from the progress hook; caught in _discharge",
}
"""Exception classes that are not project errors, each with why: internal signals that never
reach a caller."""


def _classes() -> dict[str, list[tuple[str, list[str]]]]:
    """Every class defined under nsguard_ref/ (by AST, so no optional dependency is imported):
    name -> [(file, base names)]."""
    found: dict[str, list[tuple[str, list[str]]]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if not re.search(r"^\s*class \w+\(", text, re.MULTILINE):
            continue  # no class with a base: nothing to parse for
        tree = ast.parse(text, str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                bases = [
                    b.id if isinstance(b, ast.Name) else b.attr
                    for b in node.bases
                    if isinstance(b, (ast.Name, ast.Attribute))
                ]
                rel = path.relative_to(PACKAGE).as_posix()
                found.setdefault(node.name, []).append((rel, bases))
    return found


def _derives(name: str, target: str, classes: dict[str, list[tuple[str, list[str]]]]) -> bool:
    """Whether class ``name`` has ``target`` among its ancestors (by name, through the package's
    classes and the builtins)."""
    if name == target:
        return True
    builtin = getattr(builtins, name, None)
    if isinstance(builtin, type):
        return target in {c.__name__ for c in builtin.__mro__}
    return any(_derives(b, target, classes) for _, bases in classes.get(name, []) for b in bases)


def test_every_exception_class_of_the_package_is_a_project_error() -> None:
    classes = _classes()
    exceptions = {n for n in classes if _derives(n, "BaseException", classes)}
    # the walk sees the classes that used to be outside the hierarchy, and the base itself
    assert {"NsguardError", "ExactLoweringError", "MathConversionError", "UsageError"} <= exceptions
    outside = {
        f"{n} ({where})"
        for n in exceptions
        if not _derives(n, "NsguardError", classes) and n != "NsguardError"
        for where, _ in classes[n]
    }
    assert {o.split(" ")[0] for o in outside} == set(NOT_PROJECT_ERRORS), sorted(outside)


def test_the_former_outsiders_are_project_errors_and_still_value_errors() -> None:
    from nsguard_ref.docs_mathml import MathConversionError
    from nsguard_ref.errors import LoweringError
    from nsguard_ref.lower.enclosure import ExactLoweringError

    assert issubclass(ExactLoweringError, LoweringError) and issubclass(ExactLoweringError, ValueError)
    assert issubclass(MathConversionError, NsguardError) and issubclass(MathConversionError, ValueError)


def test_an_unknown_preset_is_a_usage_error_naming_the_option() -> None:
    with pytest.raises(UsageError, match="--driver: unknown preset 'sleepy'"):
        drivers.preset("sleepy")
    with pytest.raises(UsageError, match="--preset: unknown perception preset 'foggy'"):
        perception.preset("foggy")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sim", "sumo", "--episodes", "0"], "--episodes: must be >= 1, got 0"),
        (["sim", "sumo", "--seeds", "0"], "--seeds: must be >= 1, got 0"),
        (["sim", "highway", "--trace-out", "run.txt"], "--trace-out: unknown trace format 'run.txt'"),
        (["sim", "sumo", "--no-guard", "--trace-out", "run.jsonl"], "--trace-out: records the guarded"),
        (["conform"], "give the candidate's command after --"),
        (["check", str(TRACE), "--scheduler", "nowhere"], "scheduler: missing port number"),
    ],
)
def test_a_bad_option_value_is_one_line_with_exit_code_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"nsguard-ref {argv[0]}: error: ") and message in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_a_bad_file_named_by_an_option_is_named_with_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    assert main(["conform", "--replay", str(bad), "--", "true"]) == 2
    assert f"--replay: {bad}: $: invalid JSON at line 1" in capsys.readouterr().err
    assert main(["docs", "--runs", str(bad), "--out", str(tmp_path / "docs")]) == 2
    assert f"--runs: {bad}: $: invalid JSON at line 1" in capsys.readouterr().err
    assert not (tmp_path / "docs").exists()


def test_a_file_that_cannot_be_written_is_named_by_its_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    nowhere = tmp_path / "missing" / "worst"
    (tmp_path / "missing").write_text("a file, not a folder", encoding="utf-8")
    assert main(["check", str(TRACE), "--json", "--worst-dir", str(nowhere)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nsguard-ref check: error: ") and str(tmp_path / "missing") in err
    assert os_error_text(FileNotFoundError(2, "No such file or directory", "a.toml")) == (
        "a.toml: No such file or directory"
    )
    assert os_error_text(OSError(18, "Invalid cross-device link", "a", None, "b")) == (
        "a -> b: Invalid cross-device link"
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["check", str(TRACE), "--tol", "-1"], "--tol: must be a finite number >= 0"),
        (["check", str(TRACE), "--jobs", "0"], "--jobs: must be >= 1, got 0"),
        (["conform", "--timeout", "nan", "--", "true"], "--timeout: must be a finite number >= 0"),
        (["conform", "--steps", "0", "--", "true"], "--steps: must be >= 1, got 0"),
        (["conform", "--examples", "x", "--", "true"], "--examples: not an integer: 'x'"),
    ],
)
def test_an_option_of_the_wrong_form_is_refused_by_the_parser(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    assert message in capsys.readouterr().err


def test_an_internal_value_error_is_a_traceback_not_a_usage_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import nsguard_ref.cli.sim as sim

    def broken(*_: object) -> None:
        raise ValueError("a bug deep inside")

    monkeypatch.setattr(sim, "load_params", broken)
    with pytest.raises(ValueError, match="a bug deep inside"):
        main(["sim", "sumo", "--episodes", "1", "--seeds", "1"])


def test_a_project_error_raised_anywhere_in_a_command_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import nsguard_ref.cli.sim as sim

    def refused(*_: object) -> None:
        raise NsguardError("params: refused for the test")

    monkeypatch.setattr(sim, "load_params", refused)
    assert main(["sim", "sumo", "--episodes", "1", "--seeds", "1"]) == 2
    assert capsys.readouterr().err == "nsguard-ref sim: error: params: refused for the test\n"
