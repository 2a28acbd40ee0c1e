"""Test helpers for this package and for other projects' test suites.

- :mod:`nsguard_ref.testing.strategies` — hypothesis strategies producing valid scenes and
  commands (requires ``hypothesis``, which is imported only by that module).
- :mod:`nsguard_ref.testing.crosscheck` — :func:`crosscheck` a candidate guard against the
  reference with the classes of ``nsguard-ref check``, and :func:`scripted_episodes`
  (deterministic multi-step episodes for stateful rules).
"""

from __future__ import annotations

from nsguard_ref.testing.crosscheck import CrosscheckReport, crosscheck, scripted_episodes

__all__ = ["CrosscheckReport", "crosscheck", "scripted_episodes"]
