"""The proof-obligation catalogue of DESIGN §7, as data.

Each :class:`~nsguard_ref.obligations.model.Obligation` names what it covers, states its goal and
hypotheses in words, and builds its z3 query from the derivations' results (through
:meth:`Builder.compose <nsguard_ref.obligations.builder.Builder.compose>`, which defines the very
composition the running guard evaluates, and :mod:`nsguard_ref.lower.z3`) or from the rules table
(:mod:`~nsguard_ref.obligations.qp_terms`). No formula is written here. ``proofs/README.md``
lists the catalogue with its last results; ``nsguard-ref prove`` discharges it.

One module per family, in report order:

- :mod:`~nsguard_ref.obligations.catalogue.bounds`: each rule's bound alone (``range.*``,
  ``brake.admissible``, ``template.*``, ``r1.*``, R1's cap stage, ``r5.*``);
- :mod:`~nsguard_ref.obligations.catalogue.qp`: the projection (``qp.*``);
- :mod:`~nsguard_ref.obligations.catalogue.step`: one whole guard step (``step.*``) and, last in
  the report, the whole-step invariants (``step.invariant.*``);
- :mod:`~nsguard_ref.obligations.catalogue.cap`: the sampled cap's lemma tree (``sampled.*``) and
  tightness (``tight.*``);
- :mod:`~nsguard_ref.obligations.catalogue.stages`: what they share (the compositions as the guard
  runs them, the sampled plant and its invariant J).

Parameters: ``free`` obligations quantify over every numeric parameter's valid range in
``spec/params.toml``; the profile still decides the *choices* (``r1_distance``, ``sampled``). The
whole-step invariants and the cap are free: their nonlinear core is split into small lemmas
(``cap._CAP_LEMMAS``) that each decide in under a second. Where an invariant is a documented
finding (``paper``, ``rss``, uncertain lights) the parameters are fixed at the profile's values, so
the counterexample replays through that profile's guard (``fixed_for_findings``); the
no-needless-braking obligations under ``sampled`` are still fixed (``cap._CAP_FIXED_WHY``).
"""

from __future__ import annotations

from nsguard_ref.obligations.catalogue import bounds, cap, qp, step
from nsguard_ref.obligations.catalogue.stages import PIN_SPEED_MPS, WITNESS_PREMISE_M, WITNESS_VIOLATION_M
from nsguard_ref.obligations.catalogue.step import CLASS_LIMITS, INVARIANT
from nsguard_ref.obligations.model import Obligation

__all__ = [
    "CATALOGUE",
    "CLASS_LIMITS",
    "INVARIANT",
    "PIN_SPEED_MPS",
    "WITNESS_PREMISE_M",
    "WITNESS_VIOLATION_M",
    "obligation",
]

CATALOGUE: tuple[Obligation, ...] = (
    *bounds.OBLIGATIONS,
    *qp.OBLIGATIONS,
    *step.WHOLE_STEP,
    *cap.OBLIGATIONS,
    *step.INVARIANTS,
)
"""Every obligation, in report order."""


def obligation(name: str) -> Obligation:
    """The catalogue entry called ``name``."""
    for ob in CATALOGUE:
        if ob.name == name:
            return ob
    raise KeyError(f"no obligation {name!r}; known: {', '.join(o.name for o in CATALOGUE)}")
