"""Locate the language-neutral ``spec/`` data (schemas, parameter files, vectors).

The same data must be found from a source checkout and from an installed wheel: the wheel ships
``spec/`` as ``nsguard_ref/_data/spec`` (``pyproject.toml``, hatch ``force-include``), while a
checkout (or an editable install) has it at the repository root, next to the package.
"""

from __future__ import annotations

import importlib.resources
import pathlib

__all__ = ["spec_dirs", "spec_path"]


def spec_dirs() -> tuple[pathlib.Path, ...]:
    """Return the folders searched for spec data, in order of preference.

    Returns
    -------
    tuple of pathlib.Path
        First the installed-package location ``nsguard_ref/_data/spec``, then the checkout's
        ``spec/`` next to the package. A location that is not on the file system (e.g. a zip
        import) is left out.
    """
    dirs: list[pathlib.Path] = []
    installed = importlib.resources.files("nsguard_ref") / "_data" / "spec"
    if isinstance(installed, pathlib.Path):
        dirs.append(installed)
    dirs.append(pathlib.Path(__file__).resolve().parents[1] / "spec")
    return tuple(dirs)


def spec_path(name: str) -> pathlib.Path:
    """Return the path of the spec file ``name`` (e.g. ``"scene.schema.json"``).

    Parameters
    ----------
    name : str
        File name relative to the spec folder; may contain ``/`` (e.g. ``"vectors/r1.json"``).

    Returns
    -------
    pathlib.Path
        The first existing ``<dir>/name`` among :func:`spec_dirs`.

    Raises
    ------
    FileNotFoundError
        If no spec folder holds ``name``; the message lists every folder searched.
    """
    dirs = spec_dirs()
    for folder in dirs:
        candidate = folder / name
        if candidate.exists():
            return candidate
    searched = ", ".join(str(d) for d in dirs)
    raise FileNotFoundError(
        f"spec file {name!r} not found; searched: {searched} (is the package installed with its spec data?)"
    )
