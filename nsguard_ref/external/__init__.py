"""External checks: independently written software against which the guard is validated (DESIGN §9).

- :mod:`~nsguard_ref.external.adrss` — Intel's ad-rss-lib (PyPI ``ad-rss``): R1's safe distance
  (paper Eq. 7) and the ``rss`` profile against RSS's own implementation.
- :mod:`~nsguard_ref.external.sumo` — closed loop in SUMO (PyPI ``eclipse-sumo`` + ``traci``).
- :mod:`~nsguard_ref.external.highway` — closed loop in highway-env (PyPI ``highway-env``,
  ``gymnasium``).
- :mod:`~nsguard_ref.external.report` — the guarded-vs-unguarded result table and plot they share.
- :mod:`~nsguard_ref.external.runner` — the episodes of both arms, run the same way in each
  simulator (``run_arms``), and the progress line.
- :mod:`~nsguard_ref.external.sim_trace` — a run's guarded steps as a trace for ``check``
  (``sim … --trace-out``).
- :mod:`~nsguard_ref.external.actuation` — the longitudinal actuation model a(u) (DESIGN §3) the
  simulators apply the guard's command through.

The third-party packages are optional: each module imports its package only when it is used and
raises :class:`ExternalUnavailable` (an :class:`~nsguard_ref.errors.NsguardError` and an
:class:`ImportError`) naming the ``pip install`` line when it is missing. Failures inside a
third-party call surface as :class:`ExternalError`.
"""

from __future__ import annotations

from nsguard_ref.errors import NsguardError


class ExternalError(NsguardError):
    """A third-party library or simulator refused an input or failed (the message says which)."""


class ExternalUnavailable(NsguardError, ImportError):
    """An optional third-party package is not installed; the message names the pip requirement."""

    def __init__(self, package: str, requirement: str) -> None:
        self.package = package
        self.requirement = requirement
        super().__init__(f"{package} is not installed; install it with `pip install '{requirement}'`")


__all__ = ["ExternalError", "ExternalUnavailable"]
