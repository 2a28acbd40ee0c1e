r"""CARLA adapter: ``carla.VehicleControl`` <-> :class:`~nsguard_ref.scene.Command`, and a wrapper
that guards any agent whose ``run_step`` returns a ``carla.VehicleControl``.

Sign convention — **the adapter flips the steering sign.** CARLA's ``VehicleControl.steer`` is
positive to the *right* (clockwise seen from above); our :attr:`Command.s` is positive to the
*left* (counter-clockwise, towards +y of the ego frame, DESIGN.md §3):

.. math:: s = -\,\text{steer}_\text{CARLA}, \qquad u = \text{throttle} - \text{brake}
          \quad\text{(paper Eq. 1)}

Precision: ``VehicleControl`` stores its fields as 32-bit floats. :func:`apply_command` therefore
rounds *conservatively* — throttle and :math:`|\text{steer}|` down, brake up, each by less than one
float32 ulp — so the executed command never accelerates or steers more than the guard allowed:
reading it back gives :math:`u' \le u` and :math:`|s'| \le |s|`, exactly equal when the values are
float32-representable.

The ``carla`` package (PyPI ``carla``) is imported only when a function here needs it; without it
they raise :class:`ImportError` saying ``pip install carla``.
"""

from __future__ import annotations

import logging
import numbers
from collections.abc import Callable
from types import ModuleType
from typing import Any, Generic, Protocol, TypeAlias, TypeVar

import numpy as np

from nsguard_ref.commands import FULL_BRAKE, from_controls, to_controls
from nsguard_ref.errors import SceneError
from nsguard_ref.scene import Command, Scene

__all__ = [
    "AgentLike",
    "DecisionLike",
    "GuardLike",
    "GuardedAgent",
    "VehicleControl",
    "apply_command",
    "command_from_vehicle_control",
]

_log = logging.getLogger(__name__)

VehicleControl: TypeAlias = Any
"""``carla.VehicleControl`` (typed ``Any``: the carla package ships no ``py.typed`` marker)."""

_COPIED_FIELDS = ("hand_brake", "reverse", "manual_gear_shift", "gear")


def _carla() -> ModuleType:
    try:
        import carla
    except ImportError as exc:
        raise ImportError(
            "nsguard_ref.adapters.carla needs the CARLA Python API; install it with "
            "`pip install carla` (PyPI package, matching your CARLA server's version)"
        ) from exc
    module: ModuleType = carla
    return module


def _float32_toward_zero(x: float) -> float:
    f = np.float32(x)
    if abs(float(f)) > abs(x):
        f = np.nextafter(f, np.float32(0.0))
    return float(f)


def _float32_up(x: float) -> float:
    f = np.float32(x)
    if float(f) < x:
        f = np.nextafter(f, np.float32(np.inf))
    return float(f)


def command_from_vehicle_control(ctrl: VehicleControl) -> Command:
    r"""Read a CARLA control as our command, **flipping the steering sign**.

    .. math:: u = \text{throttle} - \text{brake}, \qquad s = -\,\text{steer}_\text{CARLA}

    Parameters
    ----------
    ctrl : carla.VehicleControl
        The agent's control: throttle and brake in [0, 1], steer in [-1, 1] **positive to the
        right** (CARLA). Any object with ``throttle``, ``brake`` and ``steer`` attributes works.
        ``hand_brake``, ``reverse`` and the gear fields are not part of the command and are
        ignored here (:func:`apply_command` carries them over).

    Returns
    -------
    Command
        ``s`` positive to the left. Both pedals pressed gives ``u = throttle - brake``.

    Raises
    ------
    SceneError
        If a field is missing, not a finite number, or out of range; ``field`` is
        ``"VehicleControl.throttle"``, ``"VehicleControl.brake"`` or ``"VehicleControl.steer"``
        and the value shown is CARLA's (before the sign flip). CARLA itself does not range-check
        on the client, so e.g. ``throttle=1.5`` reaches this check.
    """
    raw: dict[str, Any] = {}
    for name in ("throttle", "brake", "steer"):
        if not hasattr(ctrl, name):
            raise SceneError(f"VehicleControl.{name}", ctrl, "attribute is missing")
        raw[name] = getattr(ctrl, name)
    steer = raw["steer"]
    is_number = isinstance(steer, numbers.Real) and not isinstance(steer, bool)
    # 0.0 - x is the exact negation and never yields -0.0.
    s_left = 0.0 - float(steer) if is_number else steer
    try:
        return from_controls(raw["throttle"], raw["brake"], s_left)
    except SceneError as exc:
        raise SceneError(f"VehicleControl.{exc.field}", raw[exc.field], exc.reason) from None


def apply_command(cmd: Command, ctrl: VehicleControl | None = None) -> VehicleControl:
    r"""Return a new ``carla.VehicleControl`` executing ``cmd``, **flipping the steering sign**.

    .. math:: (\text{throttle}, \text{brake}) = (u, 0) \text{ if } u \ge 0 \text{ else } (0, -u),
              \qquad \text{steer}_\text{CARLA} = -s

    Parameters
    ----------
    cmd : Command
        The command; ``s`` positive to the left.
    ctrl : carla.VehicleControl or None
        If given, ``hand_brake``, ``reverse``, ``manual_gear_shift`` and ``gear`` are copied from
        it (it is not modified). Otherwise they keep CARLA's defaults.

    Returns
    -------
    carla.VehicleControl
        A new control; ``steer`` positive to the right. Its float32 fields are rounded
        conservatively (throttle and ``|steer|`` down, brake up; < 1 float32 ulp), so
        ``command_from_vehicle_control(result)`` has ``u' <= cmd.u`` and ``|s'| <= |cmd.s|``,
        with equality when ``cmd``'s values are float32-representable.

    Raises
    ------
    SceneError
        If ``cmd`` is not a :class:`Command` (``field`` is ``"cmd"``).
    ImportError
        If the ``carla`` package is not installed.
    """
    throttle, brake, s_left = to_controls(cmd)
    carla = _carla()
    out = carla.VehicleControl(
        throttle=_float32_toward_zero(throttle),
        steer=_float32_toward_zero(0.0 - s_left),
        brake=_float32_up(brake),
    )
    if ctrl is not None:
        for name in _COPIED_FIELDS:
            setattr(out, name, getattr(ctrl, name))
    return out


_S = TypeVar("_S")


class DecisionLike(Protocol):
    """What :class:`GuardedAgent` needs from a guard's decision: the executed command."""

    @property
    def command(self) -> Command:
        """The guarded command :math:`x^*` (``s`` positive to the left)."""
        ...


class GuardLike(Protocol[_S]):
    """A guard: ``step(scene, state) -> (decision, next_state)``.

    ``state`` is ``None`` at the first step of an episode (and after :meth:`GuardedAgent.reset`
    when no ``initial_state`` was given); the guard then starts from its fresh state. The same
    inputs in the same order must give the same outputs (DESIGN.md §5, R1 coast).
    """

    def step(self, scene: Scene, state: _S | None, /) -> tuple[DecisionLike, _S]:
        """Guard one step; return the decision and the state for the next step."""
        ...


class AgentLike(Protocol):
    """An agent whose ``run_step`` returns a ``carla.VehicleControl`` (e.g. a CARLA
    leaderboard ``AutonomousAgent`` or ``BasicAgent``)."""

    def run_step(self, *args: Any, **kwargs: Any) -> Any:
        """Return the agent's nominal control for this step."""
        ...


class GuardedAgent(Generic[_S]):
    """Wrap an agent so every control it returns passes through the guard.

    Each :meth:`run_step`:

    1. calls ``agent.run_step(*args, **kwargs)`` (the nominal ``VehicleControl``),
    2. converts it to the proposal :math:`x_0` with :func:`command_from_vehicle_control`
       (steering sign flipped to ours, positive left),
    3. builds the scene with ``scene_fn(proposal)`` (which must use ``proposal`` as the scene's
       proposal),
    4. calls ``guard.step(scene, state)``, keeps the returned state for the next step,
    5. returns :func:`apply_command` of ``decision.command`` (sign flipped back to CARLA's),
       with ``hand_brake``/``reverse``/gear fields copied from the agent's control.

    Parameters
    ----------
    agent : AgentLike
        The wrapped agent. Other attributes (``setup``, ``sensors``, ``destroy``, ...) are
        forwarded to it.
    guard : GuardLike
        The guard.
    scene_fn : callable
        ``scene_fn(proposal: Command) -> Scene``; typically a closure reading the agent's
        detections, waypoints and ego speed for this step.
    initial_state : optional
        State passed to the first ``guard.step`` (and after :meth:`reset`); default ``None``.
    fail_safe : bool
        If ``True`` (default) an invalid proposal or scene (:class:`SceneError` from steps 2-3)
        yields the fail-safe command :data:`~nsguard_ref.commands.FULL_BRAKE` (full brake,
        steer 0), logs a warning and records the error in :attr:`last_error`; the guard is not
        called and its state is unchanged. If ``False`` the error propagates.

    Attributes
    ----------
    state : state or None
        The guard state to be passed at the next step.
    last_proposal : Command or None
        The agent's proposal at the last step (``None`` if it could not be read).
    last_decision : DecisionLike or None
        The guard's decision at the last step (``None`` after a fail-safe step).
    last_error : SceneError or None
        The error of the last step if it fell back to the fail-safe command, else ``None``.
    """

    def __init__(
        self,
        agent: AgentLike,
        guard: GuardLike[_S],
        scene_fn: Callable[[Command], Scene],
        *,
        initial_state: _S | None = None,
        fail_safe: bool = True,
    ) -> None:
        self.agent = agent
        self.guard = guard
        self.scene_fn = scene_fn
        self.fail_safe = fail_safe
        self._initial_state = initial_state
        self.state: _S | None = initial_state
        self.last_proposal: Command | None = None
        self.last_decision: DecisionLike | None = None
        self.last_error: SceneError | None = None

    def run_step(self, *args: Any, **kwargs: Any) -> VehicleControl:
        """Run the agent, guard its control, return the guarded ``carla.VehicleControl``.

        Raises
        ------
        SceneError
            Invalid proposal or scene, only when ``fail_safe`` is ``False``.
        TypeError
            If ``scene_fn`` does not return a :class:`Scene` or the decision's ``command`` is
            not a :class:`Command` (programming errors are never masked by the fail-safe).
        ValueError
            If the scene's proposal differs from the agent's (``scene_fn`` ignored it).
        """
        control = self.agent.run_step(*args, **kwargs)
        self.last_proposal = None
        try:
            proposal = command_from_vehicle_control(control)
            self.last_proposal = proposal
            scene = self.scene_fn(proposal)
        except SceneError as exc:
            if not self.fail_safe:
                raise
            self.last_decision = None
            self.last_error = exc
            _log.warning("guard input invalid, applying full brake: %s", exc)
            carla = _carla()
            keep = control if isinstance(control, carla.VehicleControl) else None
            return apply_command(FULL_BRAKE, keep)
        if not isinstance(scene, Scene):
            raise TypeError(f"scene_fn must return a Scene, got {type(scene).__name__}")
        if scene.proposal != proposal:
            raise ValueError(
                f"scene_fn returned a scene whose proposal {scene.proposal} is not the agent's "
                f"proposal {proposal}; build the scene with the proposal it is given"
            )
        decision, self.state = self.guard.step(scene, self.state)
        command = decision.command
        if not isinstance(command, Command):
            raise TypeError(f"decision.command must be a Command, got {type(command).__name__}")
        self.last_decision = decision
        self.last_error = None
        return apply_command(command, control)

    def reset(self) -> None:
        """Start a new episode: restore the initial guard state and clear the last-step records."""
        self.state = self._initial_state
        self.last_proposal = None
        self.last_decision = None
        self.last_error = None

    def __getattr__(self, name: str) -> Any:
        # Only called for attributes GuardedAgent lacks; read via __dict__ so that a
        # half-initialised instance (e.g. during unpickling) cannot recurse.
        agent = self.__dict__.get("agent")
        if agent is None or name.startswith("__"):
            raise AttributeError(name)
        return getattr(agent, name)
