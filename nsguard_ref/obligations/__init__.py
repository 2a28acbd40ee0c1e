"""Proof obligations (DESIGN §7): the catalogue as data, discharged one by one with z3.

- :mod:`~nsguard_ref.obligations.catalogue`: :data:`CATALOGUE`, every obligation.
- :mod:`~nsguard_ref.obligations.discharge`: vacuity, domain, proof, counterexample, per query.
- :mod:`~nsguard_ref.obligations.smt2`: SMT-LIB2 export and the cvc5 re-check.
- :mod:`~nsguard_ref.obligations.replay`: counterexamples as scenes replayed through the guard.
- :mod:`~nsguard_ref.obligations.report`: table, JSON and JUnit XML.

``proofs/README.md`` at the repository root explains the catalogue and holds the last results.
"""

from __future__ import annotations

from nsguard_ref.obligations.catalogue import CATALOGUE, obligation
from nsguard_ref.obligations.discharge import discharge, run, select
from nsguard_ref.obligations.model import OK_STATUSES, Obligation, Result, Status
from nsguard_ref.obligations.sources import Sources

__all__ = [
    "CATALOGUE",
    "OK_STATUSES",
    "Obligation",
    "Result",
    "Sources",
    "Status",
    "discharge",
    "obligation",
    "run",
    "select",
]
