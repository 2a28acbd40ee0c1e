"""The guard: read → reason → restrict (paper Eq. 9, Algorithm 1).

:class:`Guard` turns a scene and the previous :class:`GuardState` into a :class:`Decision` and the
next state. The rules fill the bound vector g (Eq. 4); the rules table gives D (Eq. 10); the
executed command is the exact, certified projection of the proposal onto C (Eq. 11).

Runtime contract: :meth:`Guard.step` never raises. An invalid scene (including one outside the
physical domain of :mod:`nsguard_ref.domain`), any exception while reading or reasoning about it,
or a projection that cannot be certified (or raises anything at all), yields the fail-safe command
(full brake, steer 0) with a status and the reason, which names the exception. Scenes built
through the Python API validate on construction and raise :class:`~nsguard_ref.errors.SceneError`
there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from nsguard_ref.commands import FULL_BRAKE
from nsguard_ref.constraints import BOUND_NAMES, TABLE, RulesTable
from nsguard_ref.errors import NsguardError, ProjectionError, SceneError
from nsguard_ref.formulas import Formulas
from nsguard_ref.geometry import Path as PlannedPath
from nsguard_ref.jsonio import jsonable
from nsguard_ref.params import Params, load_params
from nsguard_ref.projection import INWARD_ULPS, Projection, Projector, inward_radius
from nsguard_ref.rules import RULES, Rule, RuleContext, RuleOutput
from nsguard_ref.scene import Command, Scene

if TYPE_CHECKING:
    from nsguard_ref.rules.base import RuleState

Status = Literal["ok", "invalid_input", "projection_failed"]

FLOAT_MOVE_ULPS = INWARD_ULPS
"""How far the executed float command may lie from the exact x*, in ulps of x*'s coarser
coordinate, per coordinate (:func:`nsguard_ref.projection.inward_radius`): the projection rounds x*
inward (:func:`nsguard_ref.projection.inward_float`) when its nearest float is outside C (coupled
rows of D only)."""


def _near(x: float, exact: Fraction, radius: Fraction) -> bool:
    """Whether the float ``x`` is finite and within ``radius`` of ``exact``."""
    return math.isfinite(x) and abs(Fraction(x) - exact) <= radius


def _named(stage: str, exc: BaseException) -> str:
    """The reason of a fail-safe caused by an exception: where, which exception, its message."""
    text = str(exc)
    if len(text) > 200:
        text = text[:197] + "..."
    return f"{type(exc).__name__} while {stage}: {text}" if text else f"{type(exc).__name__} while {stage}"


@dataclass(frozen=True)
class GuardState:
    """What the guard remembers between steps (R1's coast/recovery track, keyed by rule).

    The same scenes in the same order from the same state give the same decisions.
    """

    rules: Mapping[str, RuleState] = field(default_factory=dict)
    steps: int = 0
    episode: str | None = None


@dataclass(frozen=True)
class Decision:
    """The result of one guard step, with its evidence.

    Attributes
    ----------
    command
        The executed command x* (float), inside C exactly up to float rounding of x_exact.
    proposal
        The agent's proposal x0 (``None`` when the input could not be read).
    bounds
        Each entry of g: ``coll``, ``speed``, ``red``, ``ped``, ``lat`` (1.0 where inactive);
        empty when the scene could not be read.
    binding
        Rules whose constraint is tight at x* and moved the command, e.g. ``("R1",)``.
    intervened
        Whether x* differs from x0.
    reasons
        A sentence for every active rule.
    outputs
        The full :class:`~nsguard_ref.rules.base.RuleOutput` of each rule.
    certificate
        The exact projection certificate (``None`` on fail-safe paths).
    status
        ``ok``, ``invalid_input`` or ``projection_failed``.
    reason
        Why the fail-safe command was chosen (fail-safe paths only).
    timings_s
        ``rules``, ``projection`` and ``total`` wall time of this step.
    """

    command: Command
    proposal: Command | None
    bounds: Mapping[str, float]
    binding: tuple[str, ...]
    intervened: bool
    reasons: Mapping[str, str]
    outputs: Mapping[str, RuleOutput]
    certificate: Projection | None
    status: Status
    reason: str | None = None
    timings_s: Mapping[str, float] = field(default_factory=dict)

    @property
    def command_exact(self) -> tuple[Fraction, Fraction] | None:
        """The certified :math:`x^\\star = (u, s)` as exact rationals; ``None`` without a certificate."""
        return None if self.certificate is None else self.certificate.x_exact

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the ``nsguard-ref guard`` output)."""
        cert = None
        if self.certificate is not None:
            c = self.certificate
            cert = {
                "method": c.certificate_method,
                "active_rows": list(c.active),
                "x_exact": [str(v) for v in c.x_exact],
                "multipliers": [str(v) for v in c.multipliers],
                "solver_status": c.solver_status,
                "solver_primal_residual": c.solver_primal_residual,
            }
        return {
            "command": self.command.to_dict(),
            "proposal": None if self.proposal is None else self.proposal.to_dict(),
            "bounds": {b: self.bounds.get(b) for b in BOUND_NAMES},
            "binding": list(self.binding),
            "intervened": self.intervened,
            "status": self.status,
            "reason": self.reason,
            "reasons": dict(self.reasons),
            "details": {k: jsonable(dict(o.details)) for k, o in self.outputs.items()},
            "certificate": cert,
            "timings_s": dict(self.timings_s),
        }


class Guard:
    """The safety guard for one parameter profile.

    Parameters
    ----------
    profile
        Profile name in ``spec/params.toml`` (``paper``, ``sampled``, ``rss``).
    params
        A resolved :class:`~nsguard_ref.params.Params` (overrides ``profile``).
    override
        A user TOML file or mapping applied on top of ``profile``.
    table
        The rules table (D); the shipped ``spec/rules.toml`` by default.
    rules
        The rules, in the order of the bound vector.
    """

    def __init__(
        self,
        profile: str = "paper",
        *,
        params: Params | None = None,
        override: str | Path | Mapping[str, Any] | None = None,
        table: RulesTable = TABLE,
        rules: tuple[Rule, ...] = RULES,
    ) -> None:
        self.params = params if params is not None else load_params(profile, override)
        self.formulas = Formulas(self.params)
        self.table = table
        self.rules = rules
        self.projector = Projector(table.D, closed_form=True)
        self._row_terms = [
            tuple((j, Fraction(float(c))) for j, c in enumerate(row) if c != 0.0) for row in table.D
        ]

    # -- reason ---------------------------------------------------------------------------------
    def reason(
        self, scene: Scene, state: GuardState | None = None
    ) -> tuple[dict[str, RuleOutput], GuardState]:
        """Evaluate every rule (Algorithm 1 lines 2–5); return their outputs and the next state."""
        state = state if state is not None else GuardState()
        if scene.episode != state.episode and state.steps:
            state = GuardState(episode=scene.episode)  # a new episode starts with no memory
        path = PlannedPath.from_waypoints(scene.waypoints)
        outputs: dict[str, RuleOutput] = {}
        memory: dict[str, RuleState] = {}
        for rule in self.rules:
            ctx = RuleContext(scene, self.params, self.formulas, path, state.rules.get(rule.name))
            out = rule.evaluate(ctx)
            outputs[rule.name] = out
            if out.state is not None:
                memory[rule.name] = out.state
        return outputs, GuardState(memory, state.steps + 1, scene.episode)

    def bounds(self, outputs: Mapping[str, RuleOutput]) -> dict[str, float]:
        r"""The bound vector g_act (paper Eq. 4) from the rule outputs (Algorithm 1 line 6).

        .. math::

            \mathbf{g}_\text{act}(o) = \big[g_\text{coll}, g_\text{speed}, g_\text{red},
            g_\text{ped}, g_\text{lat}\big]^\top \qquad \text{(paper Eq. 4)}

        Each entry is the smallest value of the rules that fill it, 1 when none does.

        Parameters
        ----------
        outputs
            The rule outputs of :meth:`reason`, by rule name.

        Returns
        -------
        dict
            Bound name (``coll``, ``speed``, ``red``, ``ped``, ``lat``) -> its value.
        """
        g = {b: 1.0 for b in BOUND_NAMES}
        for out in outputs.values():
            g[out.bound] = min(g[out.bound], out.value)
        return g

    # -- restrict -------------------------------------------------------------------------------
    def restrict(self, proposal: Command, bounds: Mapping[str, float]) -> Projection:
        r"""The exact projection of the proposal onto C (paper Eqs. 10–11, Algorithm 1 line 7).

        .. math::

            x^\star = \operatorname*{arg\,min}_{x \in C(o)} \tfrac12 \lVert x - x_0 \rVert_2^2,
            \qquad C(o) = \{x \in U : D x \le g(o)\} \qquad \text{(paper Eqs. 10, 11)}

        Parameters
        ----------
        proposal
            The nominal command :math:`x_0 = (u_0, s_0)` (paper Eq. 2).
        bounds
            The bound vector by name, as :meth:`bounds` returns it; the rules table turns it into
            the right-hand side :math:`g(o)` of every row of :math:`D`.

        Returns
        -------
        Projection
            The certified :math:`x^\star` with its active rows and exact multipliers.

        Raises
        ------
        ProjectionError, InfeasibleError
            As :meth:`Projector.project <nsguard_ref.projection.Projector.project>` does.
        """
        return self.projector.project((proposal.u, proposal.s), self.table.g(bounds))

    def _binding(self, proposal: Command, g: list[float], cert: Projection, exact: bool) -> tuple[str, ...]:
        """Rules with a row tight at x* (exactly) that x0 violated or whose multiplier is positive.

        Independent of how the solver breaks ties between rows that are tight at x*. ``g`` is the
        right-hand side vector; ``exact``: the float command is x* itself, and every row of D is
        ±u or ±s (then the row values are floats, compared exactly).
        """
        # rows the certificate uses with a positive multiplier (a zero one moved nothing)
        active = {i for i, lam in zip(cert.active, cert.multipliers, strict=True) if lam > 0}
        names: list[str] = []
        if exact:
            x, p = cert.x, (proposal.u, proposal.s)
            if x == p:
                return ()
            for i, row in enumerate(self.table.rows):
                if row.rule in names:
                    continue
                ((j, c),) = self._row_terms[i]
                if float(c) * x[j] == g[i] and (float(c) * p[j] > g[i] or i in active):
                    names.append(row.rule)
            return tuple(names)
        x0 = (Fraction(proposal.u), Fraction(proposal.s))
        xs = cert.x_exact
        if xs == x0:
            return ()
        for i, row in enumerate(self.table.rows):
            if row.rule in names:
                continue
            terms = self._row_terms[i]
            # float prefilter: a row off by more than 1e-9 cannot be tight
            if abs(sum(c * float(xs[j]) for j, c in terms) - g[i]) > 1e-9:
                continue
            gi = Fraction(g[i])
            if sum((c * xs[j] for j, c in terms), Fraction(0)) != gi:
                continue
            violated = sum((c * x0[j] for j, c in terms), Fraction(0)) > gi
            if violated or i in active:
                names.append(row.rule)
        return tuple(names)

    # -- the step -------------------------------------------------------------------------------
    def step(
        self, scene: Scene | Mapping[str, Any], state: GuardState | None = None
    ) -> tuple[Decision, GuardState]:
        r"""One guard step: read → reason → restrict (paper Eq. 9, Algorithm 1).

        .. math::

            \text{(i)}\ x_0 = \pi_\theta(o), \qquad
            \text{(ii)}\ g(o) = \mathcal{R}\big(\mathcal{S}(o)\big), \qquad
            \text{(iii)}\ x^\star = \Pi_{C(o)}(x_0) \qquad \text{(paper Eq. 9)}

        The proposal :math:`x_0` is read from the scene, the rules fill :math:`g` (Eq. 4,
        :meth:`reason` and :meth:`bounds`) and the command is the certified projection onto
        :math:`C(o)` (Eqs. 10–11). Never raises on bad input: see the module docstring.

        Parameters
        ----------
        scene
            The step's scene, or its JSON dict (read with :meth:`Scene.from_dict`).
        state
            The guard's state after the previous step (``None`` at the start).

        Returns
        -------
        tuple of (Decision, GuardState)
            The decision (command, bounds, binding rules, certificate, status) and the next state;
            on invalid input or a failed projection, the fail-safe command (full brake, steer 0)
            with its status and reason.
        """
        t0 = time.perf_counter()
        state = state if state is not None else GuardState()
        if not isinstance(scene, Scene):
            try:
                scene = Scene.from_dict(scene)
            except SceneError as exc:
                return self._fail_safe(None, "invalid_input", str(exc), state, t0), state
            except Exception as exc:  # anything else the reader meets: fail safe, named
                return self._fail_safe(
                    None, "invalid_input", _named("reading the scene", exc), state, t0
                ), state
        try:
            outputs, next_state = self.reason(scene, state)
            g = self.bounds(outputs)
        except Exception as exc:  # a rule that cannot reason about this scene must not go blind
            reason = _named("reasoning about the scene", exc)
            return self._fail_safe(scene.proposal, "invalid_input", reason, state, t0), state
        t1 = time.perf_counter()
        try:
            gv = self.table.g(g)
            cert = self.projector.project((scene.proposal.u, scene.proposal.s), gv)
            # with unit rows the certified x* is a float pair (the command itself): compare floats
            exact = self.projector.unit_rows and all(
                (f.numerator, f.denominator) == x.as_integer_ratio()
                for x, f in zip(cert.x, cert.x_exact, strict=True)
            )
            command = self._float_inside(cert, gv, exact)
        except NsguardError as exc:
            d = self._fail_safe(scene.proposal, "projection_failed", str(exc), state, t0, g, outputs)
            return d, next_state
        except Exception as exc:  # RuntimeError, MemoryError, ... from a backend: never unchecked
            reason = _named("projecting", exc)
            d = self._fail_safe(scene.proposal, "projection_failed", reason, state, t0, g, outputs)
            return d, next_state
        t2 = time.perf_counter()
        if exact:
            intervened = cert.x != (scene.proposal.u, scene.proposal.s)
        else:
            intervened = cert.x_exact != (Fraction(scene.proposal.u), Fraction(scene.proposal.s))
        decision = Decision(
            command=command,
            proposal=scene.proposal,
            bounds=g,
            binding=self._binding(scene.proposal, gv, cert, exact),
            intervened=intervened,
            reasons={k: o.reason for k, o in outputs.items() if o.active},
            outputs=outputs,
            certificate=cert,
            status="ok",
            timings_s={"rules": t1 - t0, "projection": t2 - t1, "total": t2 - t0},
        )
        return decision, next_state

    def _float_inside(self, cert: Projection, g: list[float], exact: bool = False) -> Command:
        """The certificate's float command, checked: in C exactly and next to the exact x*.

        The projection rounds x* inward (:func:`~nsguard_ref.projection.inward_float`): its float
        command is the nearest float of x* when that lies in C, else the float point of C nearest
        to x*. Before it is executed it must lie in C in exact arithmetic (every row of D with g's
        float values, and the box) and within :data:`FLOAT_MOVE_ULPS` ulps (of x*'s coarser
        coordinate) of x* in each coordinate, so a corrupted float solution is never executed even
        when it happens to lie inside C. ``exact``: the floats are x* itself (the caller compared
        them), at distance 0, so the distance test holds without computing the radius.
        """
        u, s = cert.x
        xu, xs = cert.x_exact
        if not exact and not self._near_exact(cert):
            raise ProjectionError(
                f"the float solution {cert.x} is not the rounding of the certified x* "
                f"({float(xu)!r}, {float(xs)!r}): refused"
            )
        if not self.projector.contains(g, (u, s)):
            raise ProjectionError(f"the float solution {cert.x} is outside C in exact arithmetic: refused")
        return Command(u, s)

    @staticmethod
    def _near_exact(cert: Projection) -> bool:
        """Whether both floats of ``cert.x`` lie within :data:`FLOAT_MOVE_ULPS` of x*."""
        radius = inward_radius(cert.x_exact, FLOAT_MOVE_ULPS)
        return all(_near(x, f, radius) for x, f in zip(cert.x, cert.x_exact, strict=True))

    def fail_safe(self, reason: str, status: Status = "invalid_input") -> Decision:
        """The fail-safe decision (full brake, steer 0) for input that never became a scene.

        What the CLI answers for an unreadable file or an empty list of scenes; ``reason`` should
        name the file.
        """
        return self._fail_safe(None, status, reason, GuardState(), time.perf_counter())

    def _fail_safe(
        self,
        proposal: Command | None,
        status: Status,
        reason: str,
        state: GuardState,
        t0: float,
        g: Mapping[str, float] | None = None,
        outputs: Mapping[str, RuleOutput] | None = None,
    ) -> Decision:
        return Decision(
            command=FULL_BRAKE,
            proposal=proposal,
            bounds=dict(g) if g is not None else {},
            binding=(),
            intervened=True,
            reasons={"fail-safe": f"full brake: {reason}"},
            outputs=dict(outputs or {}),
            certificate=None,
            status=status,
            reason=reason,
            timings_s={"total": time.perf_counter() - t0},
        )

    def run(self, scenes: list[Scene | Mapping[str, Any]], state: GuardState | None = None) -> list[Decision]:
        """Step through ``scenes`` in order, threading the state."""
        out: list[Decision] = []
        for sc in scenes:
            d, state = self.step(sc, state)
            out.append(d)
        return out
