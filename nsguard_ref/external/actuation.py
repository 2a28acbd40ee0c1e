r"""The longitudinal actuation model a(u) that turns a command into an acceleration (DESIGN §3).

.. math::
    a(u) = \begin{cases} u\, a_\text{thr} & u \ge 0 \\ u\, a_\text{brk} & u < 0 \end{cases}

with :math:`a_\text{thr}` = ``a_throttle_max_mps2`` and :math:`a_\text{brk}` = ``a_brake_max_mps2``
(full brake ``u = -1`` gives :math:`-a_\text{brk}`). This is the same model the ``sampled``
derivation inverts (:mod:`nsguard_ref.derivations.sampled`, its ``u_cap`` step); the simulators
use it to execute the guard's command, so a simulated car accelerates exactly as the guard's
sampled-data model assumes.
"""

from __future__ import annotations

import math

from nsguard_ref.errors import SceneError
from nsguard_ref.params import Params


def acceleration_mps2(u: float, params: Params) -> float:
    r"""Acceleration in m/s² (negative = braking) produced by command ``u`` in [−1, 1].

    .. math:: a(u) = u\,a_\text{thr}\ (u \ge 0), \qquad u\,a_\text{brk}\ (u < 0)

    Examples
    --------
    With the ``paper`` profile (a_thr = 3.5, a_brk = 8): ``a(0.5) = 1.75``, ``a(-0.5) = -4.0``.

    Raises
    ------
    SceneError
        If ``u`` is not a finite number in [−1, 1] (``field`` is ``"u"``).
    """
    if not isinstance(u, int | float) or not math.isfinite(u) or not -1.0 <= u <= 1.0:
        raise SceneError("u", u, "must be a finite number in [-1, 1]")
    return u * (params.a_throttle_max_mps2 if u >= 0.0 else params.a_brake_max_mps2)


def command_for_acceleration(accel_mps2: float, params: Params) -> float:
    """The command u whose acceleration a(u) is ``accel_mps2``, clipped to [−1, 1] (inverse of a(u)).

    Examples
    --------
    ``paper`` profile: ``command_for_acceleration(1.75) = 0.5``, ``command_for_acceleration(-4.0) = -0.5``,
    ``command_for_acceleration(-20.0) = -1.0`` (clipped).
    """
    if not isinstance(accel_mps2, int | float) or not math.isfinite(accel_mps2):
        raise SceneError("accel_mps2", accel_mps2, "must be a finite number")
    scale = params.a_throttle_max_mps2 if accel_mps2 >= 0.0 else params.a_brake_max_mps2
    return min(1.0, max(-1.0, accel_mps2 / scale))
