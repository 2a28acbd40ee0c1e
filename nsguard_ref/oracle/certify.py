"""The fast engine's certificate: it may stand in for the reference only once it reproduces every
conformance vector and the scripted episodes (:func:`certify_fast`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from nsguard_ref.oracle.crosscheck import crosscheck
from nsguard_ref.oracle.engines import FastCandidate
from nsguard_ref.oracle.episodes import scripted_episodes
from nsguard_ref.params import Params
from nsguard_ref.vectors.io import CONFORMANCE_TOL
from nsguard_ref.vectors.run import run_vectors


@dataclass(frozen=True)
class FastCertificate:
    """Why the fast guard may stand in for the reference under one parameter set."""

    ok: bool
    vectors: Any
    scripted_records: int
    scripted_disagreements: int
    detail: str

    def __str__(self) -> str:
        return self.detail


def certify_fast(params: Params) -> FastCertificate:
    """Certify the fast guard before it is used as an engine.

    It must reproduce every conformance vector (``spec/vectors``, to 1e-12) and agree with the
    reference to 1e-12 on the scripted episodes under ``params`` themselves (which may be a user
    override that no vector uses).
    """
    vec = run_vectors(FastCandidate, tol=CONFORMANCE_TOL)
    cc = crosscheck(FastCandidate(params), scripted_episodes(6, 40), params=params, tol=CONFORMANCE_TOL)
    bad = cc.summary.records - cc.summary.classes["agree"]
    ok = vec.ok and bad == 0
    detail = (
        f"fast guard: {vec.to_text().splitlines()[0]}; scripted episodes under profile {params.profile!r}: "
        f"{cc.summary.records - bad}/{cc.summary.records} agree to {CONFORMANCE_TOL:g}"
    )
    if not vec.ok:
        detail += "\n" + "\n".join(f"  {f}" for f in vec.failures[:10])
    if bad:
        detail += "\n" + cc.to_text()
    return FastCertificate(ok, vec, cc.summary.records, bad, detail)
