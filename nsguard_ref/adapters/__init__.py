"""Adapters between simulator/agent control types and :class:`nsguard_ref.scene.Command`.

One module per simulator; each imports its simulator package lazily, so ``nsguard_ref`` works
without any simulator installed.

- :mod:`nsguard_ref.adapters.carla` — ``carla.VehicleControl`` (steer sign flipped: CARLA's
  ``steer`` is positive to the right, our ``s`` positive to the left) and :class:`GuardedAgent`.
"""

from __future__ import annotations
