"""Symbolic derivations, one module per physical model; the only place a formula is written.

- :mod:`~nsguard_ref.derivations.rss`: R1's stopping margin (Eq. 7, and full RSS) and v_allow.
- :mod:`~nsguard_ref.derivations.template`: the stopping template (Eq. 8).
- :mod:`~nsguard_ref.derivations.bicycle`: R5's steering cap s_max.
- :mod:`~nsguard_ref.derivations.sampled`: the one-period brake-safe cap (sampled profile).
"""

from __future__ import annotations

from nsguard_ref.derivations import bicycle, rss, sampled, template
from nsguard_ref.derivations.base import Derivation, Quantity, Step

DERIVATIONS: dict[str, Derivation] = {
    d.name: d for d in (rss.DERIVATION, template.DERIVATION, bicycle.DERIVATION, sampled.DERIVATION)
}

__all__ = ["DERIVATIONS", "Derivation", "Quantity", "Step"]
