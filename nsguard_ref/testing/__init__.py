"""Test helpers for this package and for other projects' test suites.

- :mod:`nsguard_ref.testing.strategies` — hypothesis strategies producing valid scenes and
  commands (requires ``hypothesis``, which is imported only by that module).
"""

from __future__ import annotations
