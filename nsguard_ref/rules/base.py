"""What every rule shares: the context it reads, the output it returns, the rule protocol.

A rule is a procedure (paper §3.2): it reads the scene, measures the inputs of its composition
(:mod:`nsguard_ref.derivations.compositions`), evaluates that composition through its lowering
(:meth:`Formulas.evaluate <nsguard_ref.formulas.Formulas.evaluate>`) and returns one bound. The
arithmetic from measured inputs to the bound lives only in the composition, which the proof
obligations state too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeAlias

from nsguard_ref.formulas import Formulas
from nsguard_ref.geometry import Path
from nsguard_ref.paper_refs import PaperRef, PaperRefError
from nsguard_ref.params import Params
from nsguard_ref.rules.track import Track
from nsguard_ref.scene import Scene

RuleState: TypeAlias = Track
"""What a stateful rule carries from one step to the next: R1's :class:`Track` (the only
stateful rule; a new one adds its state type here as a union member)."""


@dataclass(frozen=True)
class RuleContext:
    """Everything a rule may read for one step.

    ``state`` is the rule's own state from the previous step (``None`` at the start).
    """

    scene: Scene
    params: Params
    formulas: Formulas
    path: Path
    state: RuleState | None = None


@dataclass(frozen=True)
class Hazard:
    """A longitudinal hazard behind a bound: what the sampled-data cap and the docs need.

    Attributes
    ----------
    distance_m
        Distance to the point the car must stop before (the rule's d or gap), metres.
    what
        Short description, e.g. ``"vehicle (channel A)"``.
    """

    distance_m: float
    what: str


@dataclass(frozen=True)
class RuleOutput:
    """One rule's contribution to the bound vector g (paper Eq. 4).

    Attributes
    ----------
    rule
        ``"R1"`` … ``"R5"``.
    bound
        The entry of g it fills: ``coll``, ``speed``, ``red``, ``ped`` or ``lat``.
    value
        The bound: u-bounds in [−1, 1], the steering cap in (0, 1].
    active
        Whether the rule restricts anything this step (value < 1).
    reason
        Human-readable sentence, e.g. ``"R1: vehicle at 12.4 m on path, v_allow 7.9 m/s"``.
    details
        Numbers behind the bound (gap, v_allow, confidence, ...), for reports and the docs.
    hazard
        The distance the bound protects, for longitudinal rules that have one.
    state
        The rule's state for the next step (stateful rules only).
    trace
        What the rule measured on the way to its bound, for pictures and reports (R1: the path it
        gated on and every gate test; R4: every pedestrian it tested); ``None`` for rules with
        nothing to show. Not part of the guard's output or the conformance vectors.
    """

    rule: str
    bound: str
    value: float
    active: bool
    reason: str
    details: Mapping[str, Any] = field(default_factory=dict)
    hazard: Hazard | None = None
    state: RuleState | None = None
    trace: Any = None


@dataclass(frozen=True)
class RuleLinks:
    """What a rule is linked to, as data: the fidelity table, the docs' cross links and the
    obligations' index are generated from it (nothing is found by searching prose).

    Attributes
    ----------
    paper
        The paper (and DESIGN.md) items the rule implements; the first is the rule itself
        (``R1``), then its equations, its lines of Algorithm 1 and the parts it names
        (``R1 emergency cap``), which obligations and fidelity rows may refer to.
    derivations
        The derivations its composition uses (names in
        :data:`~nsguard_ref.derivations.DERIVATIONS`), with every option on.
    obligations
        Name prefixes of its obligations in the proof catalogue (``"r1."``, ``"range.coll"``).

    Raises
    ------
    PaperRefError
        If ``paper`` does not start with a rule reference, or an entry is not a :class:`PaperRef`.
    """

    paper: tuple[PaperRef, ...]
    derivations: tuple[str, ...]
    obligations: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.paper or not all(isinstance(r, PaperRef) for r in self.paper):
            raise PaperRefError(f"rule links paper: expected PaperRef items, got {self.paper!r}")
        if self.paper[0].kind != "rule":
            raise PaperRefError(f"rule links paper: the first item must be the rule, got {self.paper[0]}")

    @property
    def rule(self) -> PaperRef:
        """The rule itself (``R1`` …)."""
        return self.paper[0]

    def owns(self, obligation: str) -> bool:
        """Whether the obligation ``obligation`` (a catalogue name) is one of the rule's."""
        return any(obligation.startswith(p) for p in self.obligations)


class Rule(Protocol):
    """A safety rule: ``name`` (R1…), the ``bound`` it fills, ``links`` and ``evaluate``."""

    name: str
    bound: str
    title: str
    links: RuleLinks

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        r"""The rule's entry of the bound vector for one step (paper Eq. 4).

        .. math::

            g_\bullet(o) \in [-1, 1] \ \text{(a bound on } u\text{)} \quad\text{or}\quad
            g_\text{lat}(o) \in (0, 1] \ \text{(a cap on } |s|\text{)},
            \qquad \mathbf{g}_\text{act}(o) = [g_\text{coll}, g_\text{speed}, g_\text{red},
            g_\text{ped}, g_\text{lat}]^\top \quad \text{(paper Eq. 4)}

        The longitudinal rules instantiate the template of paper Eq. 8 (R1 through Eqs. 5–7);
        R5 is the bicycle-model cap. The arithmetic is the rule's composition
        (:mod:`nsguard_ref.derivations.compositions`), evaluated through ``ctx.formulas``.

        Parameters
        ----------
        ctx
            The step's scene, parameters, lowered formulas, planned path and the rule's own state
            from the previous step.

        Returns
        -------
        RuleOutput
            The bound (1 when the rule imposes nothing), why, the numbers behind it, the hazard it
            protects and, for a stateful rule, its next state.
        """
        ...


def inactive(
    rule: str, bound: str, why: str, state: RuleState | None = None, trace: Any = None
) -> RuleOutput:
    """A rule that imposes nothing this step (bound 1)."""
    return RuleOutput(rule, bound, 1.0, False, f"{rule}: {why}", {}, None, state, trace)
