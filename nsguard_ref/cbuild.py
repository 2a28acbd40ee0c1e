"""Compile C with the system compiler: the generated lowering (tests) and the C guard.

One place decides the compiler and its flags: ``$CC`` if set, else ``cc``; C99, warnings as
errors, ``-O2``, no floating-point contraction (``-ffp-contract=off``: ``a*b + c`` is two roundings
as in Python and numpy, never one fused multiply-add) and a real call of the C library's ``pow``
(``-fno-builtin-pow``): Python's ``x**2`` calls it, and the compiler would otherwise fold
``pow(x, 2)`` into ``x*x``, which the library's ``pow`` misses by an ulp now and then.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Final

from nsguard_ref.errors import NsguardError

__all__ = ["CFLAGS", "BuildError", "compile_c", "find_cc"]

CFLAGS: Final[tuple[str, ...]] = (
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-ffp-contract=off",
    "-fno-fast-math",
    "-fno-builtin-pow",
)
"""Flags every build uses (documented in ``docs/crosscheck-any-language.md``)."""


class BuildError(NsguardError):
    """The C compiler is missing or rejected the sources."""


def find_cc() -> str:
    """The C compiler: ``$CC`` or ``cc`` on the PATH.

    Raises
    ------
    BuildError
        If neither is found.
    """
    cc = os.environ.get("CC", "cc")
    found = shutil.which(cc)
    if found is None:
        raise BuildError(f"no C compiler: {cc!r} is not on the PATH (set $CC)")
    return found


def compile_c(
    sources: Sequence[str | Path],
    out: str | Path,
    *,
    include: Sequence[str | Path] = (),
    shared: bool = False,
    extra: Sequence[str] = (),
) -> Path:
    """Compile ``sources`` into the executable (or, with ``shared``, the shared library) ``out``.

    Returns
    -------
    pathlib.Path
        ``out``, written.

    Raises
    ------
    BuildError
        With the compiler's messages, if it fails.
    """
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    cmd = [find_cc(), *CFLAGS, *extra]
    if shared:
        cmd += ["-shared", "-fPIC"]
    cmd += [f"-I{d}" for d in include]
    cmd += [os.fspath(s) for s in sources]
    cmd += ["-o", os.fspath(target), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr.strip()}")
    return target
