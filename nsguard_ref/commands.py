r"""Conversions between pedal/steering controls and the signed command :math:`x = [u, s]`.

The paper (Eq. 1) collapses throttle :math:`\tau \in [0, 1]` and brake :math:`\beta \in [0, 1]` into
one signed scalar,

.. math:: u = \tau - \beta, \qquad x = [u, s]^\top \in [-1, 1]^2,

which loses no actuation authority because the two pedals are mutually exclusive on a road
vehicle. :func:`from_controls` and :func:`to_controls` are exact inverses on that mutually
exclusive domain (``throttle == 0 or brake == 0``); a pair with both pedals pressed maps to
:math:`u = \tau - \beta` and comes back as the single pedal of the difference.

Steering here uses **our** sign convention: positive to the left (counter-clockwise). Simulator
conventions (CARLA: positive to the right) are handled by :mod:`nsguard_ref.adapters`.
"""

from __future__ import annotations

import math
import numbers
from typing import Final

from nsguard_ref.errors import SceneError
from nsguard_ref.scene import Command

__all__ = ["FULL_BRAKE", "from_controls", "to_controls"]

FULL_BRAKE: Final = Command(u=-1.0, s=0.0)
"""The fail-safe command: full brake (``u = -1``), wheels straight (``s = 0``).

Always physically available (DESIGN.md §3) and inside every feasible set the rules build.
"""


def _control(value: object, name: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(name, value, f"expected a number, not {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise SceneError(name, value, "must be a finite number (NaN and ±inf are not allowed)")
    if not lo <= x <= hi:
        raise SceneError(name, value, f"must lie in [{lo:g}, {hi:g}]")
    return x


def from_controls(throttle: float, brake: float, steer: float) -> Command:
    r"""Build the command :math:`[u, s]` from pedal and steering controls (paper Eq. 1).

    .. math:: u = \tau - \beta, \qquad s = \text{steer}

    Parameters
    ----------
    throttle : float
        Throttle :math:`\tau`, dimensionless, in [0, 1].
    brake : float
        Brake :math:`\beta`, dimensionless, in [0, 1]. Both pedals pressed is allowed and maps to
        the difference :math:`\tau - \beta`.
    steer : float
        Steering, dimensionless, in [-1, 1], **positive to the left** (counter-clockwise). A
        CARLA ``VehicleControl.steer`` must be negated first
        (:func:`nsguard_ref.adapters.carla.command_from_vehicle_control` does it).

    Returns
    -------
    Command

    Raises
    ------
    SceneError
        If an argument is not a finite number in its range; ``field`` is the argument's name
        (``"throttle"``, ``"brake"`` or ``"steer"``).

    Examples
    --------
    >>> from_controls(0.25, 0.0, 0.5)
    Command(u=0.25, s=0.5)
    >>> from_controls(0.0, 1.0, 0.0) == FULL_BRAKE
    True
    """
    tau = _control(throttle, "throttle", 0.0, 1.0)
    beta = _control(brake, "brake", 0.0, 1.0)
    s = _control(steer, "steer", -1.0, 1.0)
    # tau - beta is exact when one pedal is 0 (x - 0 = x, 0 - x = -x), hence the exact inverse.
    return Command(u=tau - beta, s=s)


def to_controls(cmd: Command) -> tuple[float, float, float]:
    r"""Split a command into pedal and steering controls; the inverse of :func:`from_controls`.

    .. math::
        (\tau, \beta) = (u, 0) \text{ if } u \ge 0, \qquad (0, -u) \text{ if } u < 0

    Parameters
    ----------
    cmd : Command
        The command :math:`[u, s]`.

    Returns
    -------
    throttle, brake, steer : float
        Throttle and brake in [0, 1], never both non-zero; steer in [-1, 1], positive to the left
        (our convention; negate it for CARLA). ``-0.0`` is normalised to ``0.0``.

    Raises
    ------
    SceneError
        If ``cmd`` is not a :class:`~nsguard_ref.scene.Command` (``field`` is ``"cmd"``).

    Examples
    --------
    >>> to_controls(Command(-0.5, 0.25))
    (0.0, 0.5, 0.25)
    """
    if not isinstance(cmd, Command):
        raise SceneError("cmd", cmd, f"expected a Command, not {type(cmd).__name__}")
    # Adding 0.0 turns -0.0 into 0.0 and leaves every other float unchanged.
    if cmd.u >= 0.0:
        return (cmd.u + 0.0, 0.0, cmd.s + 0.0)
    return (0.0, -cmd.u, cmd.s + 0.0)
