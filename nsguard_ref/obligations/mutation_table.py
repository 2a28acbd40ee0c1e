"""The mutation suite as data, and the source tree it mutates.

:data:`CATALOGUE_FILE` (``mutations.toml`` next to this module, shipped with the package) lists
one-line defects of the guard's source; :func:`load` parses and checks it, :func:`select` picks
mutations by name. A :class:`Layout` says where a copy of the package keeps its source and its
spec; :func:`copy_sources` makes such a copy and :func:`apply` mutates it (never the tree itself).
:mod:`~nsguard_ref.obligations.mutations` runs the suite and scores it.
"""

from __future__ import annotations

import fnmatch
import shutil
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nsguard_ref.errors import NsguardError

__all__ = [
    "CATALOGUE_FILE",
    "Layout",
    "Mutation",
    "MutationError",
    "apply",
    "check",
    "copy_sources",
    "current_layout",
    "load",
    "select",
]

CATALOGUE_FILE: Path = Path(__file__).with_name("mutations.toml")
"""The shipped mutation suite."""

_ROOTS = ("nsguard_ref", "spec")
_KEYS = frozenset({"name", "file", "find", "replace", "why", "expect_uncaught"})
_REQUIRED = ("name", "file", "find", "replace", "why")


class MutationError(NsguardError):
    """The mutation suite cannot be run as asked (bad catalogue, stale ``find``, red baseline)."""


# ------------------------------------------------------------------------------ the catalogue


@dataclass(frozen=True)
class Mutation:
    """One one-line defect.

    Attributes
    ----------
    name
        Unique name, e.g. ``"r1.no_throttle_block"``.
    file
        Path relative to the repository root, under ``nsguard_ref/`` or ``spec/``.
    find
        Text that must occur exactly once in ``file``.
    replace
        Its replacement.
    why
        What the mutation breaks, in one line.
    expect_uncaught
        Why prove is not expected to catch it, or ``None`` (it must be caught).
    """

    name: str
    file: str
    find: str
    replace: str
    why: str
    expect_uncaught: str | None = None


def _parse_entry(i: int, raw: Any, origin: str) -> Mutation:
    where = f"{origin}: mutation {i + 1}"
    if not isinstance(raw, dict):
        raise MutationError(f"{where}: expected a table, got {type(raw).__name__}")
    if isinstance(raw.get("name"), str) and raw["name"]:
        where = f"{origin}: mutation {raw['name']!r}"
    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise MutationError(
            f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(_KEYS))}"
        )
    for key in _REQUIRED:
        if not isinstance(raw.get(key), str) or (key != "replace" and not raw[key].strip()):
            raise MutationError(f"{where}: `{key}` must be a non-empty string")
    extra = raw.get("expect_uncaught")
    if extra is not None and (not isinstance(extra, str) or not extra.strip()):
        raise MutationError(f"{where}: `expect_uncaught` must be a non-empty string (the reason)")
    file = raw["file"]
    parts = Path(file).parts
    if Path(file).is_absolute() or ".." in parts or len(parts) < 2 or parts[0] not in _ROOTS:
        raise MutationError(
            f"{where}: file {file!r} must be a relative path under nsguard_ref/ or spec/ (no '..')"
        )
    if raw["find"] == raw["replace"]:
        raise MutationError(f"{where}: `replace` equals `find`, so nothing is mutated")
    if "\n" in raw["why"]:
        raise MutationError(f"{where}: `why` must be one line")
    return Mutation(raw["name"], file, raw["find"], raw["replace"], raw["why"].strip(), extra)


def load(path: Path | None = None) -> tuple[Mutation, ...]:
    """Parse a mutation catalogue (default :data:`CATALOGUE_FILE`).

    Raises
    ------
    MutationError
        On a malformed entry or a duplicated name (the message names the mutation).
    """
    file = CATALOGUE_FILE if path is None else Path(path)
    try:
        doc = tomllib.loads(file.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise MutationError(f"{file}: not valid TOML ({exc})") from exc
    if doc.get("schema_version") != 1:
        raise MutationError(f"{file}: schema_version must be 1 (got {doc.get('schema_version')!r})")
    unknown = sorted(set(doc) - {"schema_version", "mutation"})
    if unknown:
        raise MutationError(f"{file}: unknown top-level key(s) {', '.join(unknown)}")
    entries = doc.get("mutation", [])
    if not isinstance(entries, list) or not entries:
        raise MutationError(f"{file}: no [[mutation]] entries")
    out = [_parse_entry(i, raw, str(file)) for i, raw in enumerate(entries)]
    seen: set[str] = set()
    for m in out:
        if m.name in seen:
            raise MutationError(f"{file}: mutation name {m.name!r} is used twice")
        seen.add(m.name)
    return tuple(out)


def select(mutations: Sequence[Mutation], pattern: str | None) -> tuple[Mutation, ...]:
    """The mutations whose name matches the shell-style ``pattern`` (all when ``None``)."""
    if pattern is None:
        return tuple(mutations)
    chosen = tuple(m for m in mutations if fnmatch.fnmatchcase(m.name, pattern))
    if not chosen:
        raise MutationError(f"no mutation matches {pattern!r}")
    return chosen


# ------------------------------------------------------------------------------ source layout


@dataclass(frozen=True)
class Layout:
    """Where a copy of the package keeps its source and its spec.

    Attributes
    ----------
    package_dir
        The ``nsguard_ref`` folder.
    spec_dir
        The spec folder that package reads: ``<root>/spec`` next to it (a checkout), or
        ``nsguard_ref/_data/spec`` inside it (an installed wheel).
    """

    package_dir: Path
    spec_dir: Path

    @property
    def root(self) -> Path:
        """The folder that holds ``nsguard_ref`` (what goes on ``PYTHONPATH``)."""
        return self.package_dir.parent

    @property
    def installed(self) -> bool:
        """Whether the spec ships inside the package (wheel layout)."""
        return self.package_dir in self.spec_dir.parents

    def path(self, file: str) -> Path:
        """The file a catalogue path (``nsguard_ref/…`` or ``spec/…``) names in this layout."""
        head, *rest = Path(file).parts
        base = self.package_dir if head == "nsguard_ref" else self.spec_dir
        return base.joinpath(*rest)


def current_layout() -> Layout:
    """The layout of the running ``nsguard_ref`` (an editable checkout or an installed wheel).

    Raises
    ------
    MutationError
        If the spec folder it reads is neither inside the package nor next to it.
    """
    import nsguard_ref
    from nsguard_ref._resources import spec_path

    package_dir = Path(nsguard_ref.__file__).resolve().parent
    spec_dir = spec_path("params.toml").resolve().parent
    layout = Layout(package_dir, spec_dir)
    if not layout.installed and spec_dir != package_dir.parent / "spec":
        raise MutationError(
            f"the package at {package_dir} reads its spec from {spec_dir}, which is neither "
            f"{package_dir / '_data' / 'spec'} nor {package_dir.parent / 'spec'}: cannot copy it"
        )
    return layout


def _count(mutation: Mutation, layout: Layout) -> tuple[Path, str, int]:
    file = layout.path(mutation.file)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        return file, "", -1
    return file, text, text.count(mutation.find)


def _mismatch(mutation: Mutation, file: Path, n: int) -> str:
    if n < 0:
        return f"mutation {mutation.name!r}: file {mutation.file} does not exist ({file})"
    return (
        f"mutation {mutation.name!r}: `find` text {mutation.find!r} occurs {n} times in "
        f"{mutation.file}, must occur exactly once"
    )


def check(mutations: Iterable[Mutation], layout: Layout | None = None) -> None:
    """Check that every ``find`` occurs exactly once in its file.

    Raises
    ------
    MutationError
        Listing every mutation whose ``find`` does not match (one line each).
    """
    where = current_layout() if layout is None else layout
    problems = []
    for m in mutations:
        file, _, n = _count(m, where)
        if n != 1:
            problems.append(_mismatch(m, file, n))
    if problems:
        raise MutationError(f"{len(problems)} mutation(s) no longer apply:\n  " + "\n  ".join(problems))


def apply(mutation: Mutation, layout: Layout) -> None:
    """Apply ``mutation`` in place to the file it names in ``layout`` (a copy, never the tree).

    Raises
    ------
    MutationError
        If ``find`` does not occur exactly once there.
    """
    file, text, n = _count(mutation, layout)
    if n != 1:
        raise MutationError(_mismatch(mutation, file, n))
    file.write_text(text.replace(mutation.find, mutation.replace), encoding="utf-8")


_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo")


def copy_sources(source: Layout, dest: Path) -> Layout:
    """Copy the package (and, from a checkout, its ``spec/``) into ``dest``; return the copy's layout.

    Byte-code caches are left out, so the copy runs exactly the source it holds.
    """
    package = dest / "nsguard_ref"
    shutil.copytree(source.package_dir, package, ignore=_IGNORE)
    if source.installed:
        spec = package / source.spec_dir.relative_to(source.package_dir)
    else:
        spec = dest / "spec"
        shutil.copytree(source.spec_dir, spec, ignore=_IGNORE)
    return Layout(package, spec)
