"""The guard, the projection, the oracle and the rules document what they compute.

Walks the modules' source with :mod:`ast` (no import side effects): every public function, method
and class has a docstring; every rule's ``evaluate`` is a numpydoc docstring with the ``.. math::``
of the bound it emits and the paper's equation number; the guard's step and the projection name
the equations they realise (paper Eq. 9; Eqs. 10–11). Closures nested in functions are not API
and are not required to have one.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

import nsguard_ref

PACKAGE = Path(nsguard_ref.__file__).parent
MODULES = sorted(
    [
        PACKAGE / "guard.py",
        PACKAGE / "projection.py",
        PACKAGE / "projection_exact.py",
        PACKAGE / "projection_numeric.py",
        *(PACKAGE / "oracle").glob("*.py"),
        *(PACKAGE / "rules").glob("*.py"),
    ]
)
RULE_MODULES = sorted(
    p for p in (PACKAGE / "rules").glob("r[0-9]_*.py") if "    def evaluate(" in p.read_text(encoding="utf-8")
)
"""The modules that define a rule (a class with ``evaluate``; r1_objects holds R1's measurements)."""

Def = ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def api_defs(tree: ast.Module) -> Iterator[tuple[str, Def]]:
    """Every def and class at module level or in a class body (at any depth), by dotted name."""

    def walk(node: ast.AST, prefix: str) -> Iterator[tuple[str, Def]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, Def):
                yield prefix + child.name, child
                if isinstance(child, ast.ClassDef):  # a function's body holds closures, not API
                    yield from walk(child, f"{prefix}{child.name}.")

    yield from walk(tree, "")


def undocumented(tree: ast.Module) -> list[str]:
    """Public (no leading underscore) defs and classes without a docstring."""
    return [
        f"{name} (line {node.lineno})"
        for name, node in api_defs(tree)
        if not node.name.startswith("_") and not ast.get_docstring(node)
    ]


def docstring_of(path: Path, dotted: str) -> str:
    for name, node in api_defs(_tree(path)):
        if name == dotted:
            return ast.get_docstring(node) or ""
    raise AssertionError(f"{path.name} has no {dotted}")


def test_modules_are_found() -> None:
    names = {p.name for p in MODULES}
    assert {"guard.py", "projection.py", "engines.py", "report.py", "base.py"} <= names
    assert [p.name for p in RULE_MODULES] == [
        "r1_collision.py",
        "r2_speed.py",
        "r3_red_light.py",
        "r4_pedestrian.py",
        "r5_steering.py",
    ]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_public_def_has_a_docstring(path: Path) -> None:
    missing = undocumented(_tree(path))
    assert not missing, f"{path.name}: no docstring on {', '.join(missing)}"


def _evaluates(path: Path) -> list[tuple[str, str]]:
    found = [
        (name, ast.get_docstring(node) or "")
        for name, node in api_defs(_tree(path))
        if name.endswith(".evaluate")
    ]
    assert found, f"{path.name} defines no evaluate"
    return found


@pytest.mark.parametrize("path", [*RULE_MODULES, PACKAGE / "rules" / "base.py"], ids=lambda p: p.stem)
def test_rule_evaluate_states_its_bound_and_equation(path: Path) -> None:
    for name, doc in _evaluates(path):
        assert ".. math::" in doc, f"{path.name}: {name} has no .. math:: block"
        assert re.search(r"\bEqs?\. ?\d", doc), f"{path.name}: {name} names no paper equation"
        for section in ("Parameters\n----------", "Returns\n-------"):
            assert section in doc, f"{path.name}: {name} has no numpydoc {section.splitlines()[0]}"


def test_r1_names_its_four_steps_and_the_others_the_template() -> None:
    r1 = docstring_of(PACKAGE / "rules" / "r1_collision.py", "R1Collision.evaluate")
    for eq in ("Eq. 5", "Eq. 6", "Eq. 7", "Eq. 8"):
        assert eq in r1, f"R1's evaluate does not name {eq}"
    for module, cls in (
        ("r2_speed", "R2SpeedLimit"),
        ("r3_red_light", "R3RedLight"),
        ("r4_pedestrian", "R4Pedestrian"),
    ):
        doc = docstring_of(PACKAGE / "rules" / f"{module}.py", f"{cls}.evaluate")
        assert "Eq. 8" in doc and "v_\\text{stop}" in doc, f"{cls}.evaluate: template (Eq. 8) and its v_stop"


@pytest.mark.parametrize(
    ("module", "dotted", "pattern"),
    [
        ("guard.py", "Guard.step", r"Eq\. 9"),
        ("guard.py", "Guard.bounds", r"Eq\. 4"),
        ("guard.py", "Guard.restrict", r"Eqs\. 10\W+11"),
        ("projection.py", "Projector.project", r"Eqs\. 10\W+11"),
    ],
)
def test_guard_and_projection_name_their_equations(module: str, dotted: str, pattern: str) -> None:
    doc = docstring_of(PACKAGE / module, dotted)
    assert ".. math::" in doc, f"{dotted} has no .. math:: block"
    assert re.search(pattern, doc), f"{dotted} does not name {pattern!r}"


def test_the_walk_catches_a_missing_docstring() -> None:
    """A public method without a docstring is reported; private names and closures are not."""
    tree = ast.parse(
        "class A:\n"
        '    """doc"""\n'
        "    def f(self):\n"
        "        def inner():\n"
        "            pass\n"
        "    def _g(self):\n"
        "        pass\n"
        "class _B:\n"
        "    def h(self):\n"
        "        pass\n"
    )
    assert undocumented(tree) == ["A.f (line 3)", "_B.h (line 9)"]
