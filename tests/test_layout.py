"""The layout's contracts: the import layers run one way and no module imports itself round a
cycle (docs/architecture.md). ``lint-imports`` (import-linter, configured in pyproject.toml) checks
the layers and the packages' siblings; the module-level cycle check here reads the same import
graph (grimp, import-linter's own) with every function-local import counted."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from collections.abc import Mapping, Set
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parents[1]


def cycles(graph: Mapping[str, Set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_the_cycle_finder_finds_a_planted_cycle_and_nothing_else() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"d"}}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_of_the_package_imports_itself_round_a_cycle() -> None:
    """Every import counts, function-local and type-only ones included: a type-only import is
    not run, but a reader (and a drawing of the structure) follows it like any other."""
    g = grimp.build_graph("nsguard_ref", exclude_type_checking_imports=False)
    graph = {m: set(g.find_modules_directly_imported_by(m)) for m in g.modules}
    assert cycles(graph) == []


def test_the_import_contracts_hold() -> None:
    """lint-imports: the layers run one way (derivations -> lower -> formulas -> rules -> guard
    -> consumers -> commands) and no package's modules import each other round a cycle."""
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    run = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "0 broken" in run.stdout


def private_imports(source: str) -> list[str]:
    """``from nsguard_ref… import _name`` lines in ``source`` (a module's private name taken by
    another module)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("nsguard_ref"):
            out += [
                f"line {node.lineno}: from {node.module} import {a.name}"
                for a in node.names
                if a.name.startswith("_") and not a.name.startswith("__")
            ]
    return out


def test_the_private_import_finder_finds_a_planted_one() -> None:
    assert private_imports("from nsguard_ref.x import a, _b\nfrom os import _exit\n") == [
        "line 1: from nsguard_ref.x import _b"
    ]


def test_no_module_takes_a_private_name_of_another() -> None:
    """What one module of the package uses from another is public in it (named without a leading
    underscore): a private name is free to change with its module alone."""
    package = Path(__file__).resolve().parents[1] / "nsguard_ref"
    found = [
        f"{p.relative_to(package.parent)}: {hit}"
        for p in sorted(package.rglob("*.py"))
        if "generated" not in p.parts
        for hit in private_imports(p.read_text(encoding="utf-8"))
    ]
    assert found == []
