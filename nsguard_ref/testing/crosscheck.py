"""Cross-check a Python guard against the reference, inside another project's test suite.

:func:`crosscheck` replays scenes through the reference and through the candidate and classifies
every step exactly as ``nsguard-ref check`` classifies a trace record (``agree``, ``unsafe``,
``conservative``, ``bound_mismatch``, ``invalid``; see :mod:`nsguard_ref.oracle`)::

    from hypothesis import given
    from nsguard_ref.testing import crosscheck
    from nsguard_ref.testing.strategies import scenes

    @given(scenes())
    def test_my_guard_is_never_unsafe(scene):
        crosscheck(my_guard, [scene], independent=True).assert_safe()

:func:`scripted_episodes` gives deterministic multi-step episodes (a closing leader, a red light,
a crossing pedestrian, a fast curve, an obstacle that vanishes and is coasted, radar-only debris)
for the stateful parts of a guard, which single hypothesis scenes do not reach.

A candidate is any of:

- a callable ``scene -> output``;
- an object with ``.step(scene, state) -> (output, next_state)`` (``state`` is ``None`` at the
  start of each episode; the candidate's state is threaded per episode like the reference's);

where ``output`` is a :class:`~nsguard_ref.scene.Command`, a ``(Command, bounds)`` pair with
``bounds`` a mapping over ``coll, speed, red, ped, lat`` (any subset) or ``None``, a mapping
``{"u": ..., "s": ...}``, or an object with ``.command`` and ``.bounds`` (such as the reference's
own :class:`~nsguard_ref.guard.Decision`).

The implementation is :mod:`nsguard_ref.oracle.crosscheck` (the oracle's classifier and replay on
a live candidate) and :mod:`nsguard_ref.oracle.episodes`; this module is their public face.
"""

from __future__ import annotations

from nsguard_ref.oracle.crosscheck import CrosscheckReport, crosscheck
from nsguard_ref.oracle.episodes import scripted_episodes

__all__ = ["CrosscheckReport", "crosscheck", "scripted_episodes"]
