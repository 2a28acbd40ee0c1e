"""The symbolic expressions the catalogue is built from, replaceable for mutation tests.

By default every entry is a result of :mod:`nsguard_ref.derivations` (``"rss.v_allow_rss"`` is
``DERIVATIONS["rss"].result("v_allow_rss")``), so a change to a derivation changes what is proved.
:meth:`Sources.replace` returns a copy with one expression swapped — how a test weakens a bound
(drops the reaction term, the square in ``s_max``, ...) and watches which obligations fail.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import sympy as sp

from nsguard_ref.derivations import DERIVATIONS

USED: tuple[str, ...] = (
    "rss.d_safe_rss",
    "rss.v_allow_rss",
    "template.v_stop",
    "template.g_clipped",
    "bicycle.s_max",
    "bicycle.a_lat",
    "sampled.h",
    "sampled.h_act",
    "sampled.v_next",
    "sampled.d_next",
    "sampled.u_cap",
    "sampled.a_cap_act",
)
"""Every derivation result the catalogue reads, as ``"<derivation>.<result>"``."""


@dataclass(frozen=True)
class Sources:
    """A read-only map from ``"<derivation>.<result>"`` to the sympy expression used.

    Attributes
    ----------
    exprs
        The expressions, keyed like :data:`USED`.
    replaced
        Names whose expression is not the derivation's own (empty for the shipped catalogue).
    """

    exprs: Mapping[str, sp.Expr]
    replaced: tuple[str, ...] = ()

    @classmethod
    def default(cls) -> Sources:
        """The derivations' own results."""
        out: dict[str, sp.Expr] = {}
        for key in USED:
            derivation, result = key.split(".")
            out[key] = DERIVATIONS[derivation].result(result)
        return cls(MappingProxyType(out))

    def __getitem__(self, key: str) -> sp.Expr:
        if key not in self.exprs:
            raise KeyError(f"unknown source {key!r}; known: {', '.join(self.exprs)}")
        return self.exprs[key]

    def replace(self, key: str, expr: sp.Expr) -> Sources:
        """A copy with ``key`` set to ``expr`` (for tests that weaken a formula)."""
        if key not in self.exprs:
            raise KeyError(f"unknown source {key!r}; known: {', '.join(self.exprs)}")
        out = dict(self.exprs)
        out[key] = expr
        return Sources(MappingProxyType(out), tuple(sorted({*self.replaced, key})))
