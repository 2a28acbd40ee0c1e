r"""The oracle: classify a candidate guard's outputs against the reference (DESIGN.md §8).

For every record (a scene, the candidate's executed command :math:`x_c` and optionally its
bounds) the reference computes the bound vector :math:`g` (paper Eq. 4), the feasible set

.. math:: C = \{x \in [-1, 1]^2 : D x \le g\} \qquad \text{(paper Eq. 10)}

and the certified projection :math:`x^\star` of the proposal onto it (paper Eq. 11). The record
is then one of:

``agree``
    :math:`\lVert x_c - x^\star \rVert_\infty \le \text{tol}`.
``unsafe``
    :math:`x_c \notin C` (and not within tol of :math:`x^\star`): the candidate let through a
    command the rules forbid. The worst class.
``conservative``
    :math:`x_c \in C` but not within tol of :math:`x^\star`: a needless intervention.
``bound_mismatch``
    The candidate reported a bound that differs from the reference's by more than tol; the rule
    is named (``coll`` → R1, ``speed`` → R2, ``red`` → R3, ``ped`` → R4, ``lat`` → R5).
``invalid``
    The record could not be read (line number and reason), or its step does not follow the
    previous step of its episode. Checking continues with the next record.

Precedence. A record has one *class*, the worst that applies:
``invalid > unsafe > bound_mismatch > conservative > agree``. The *command class* (``agree``,
``conservative`` or ``unsafe``) and the per-rule bound mismatches are also counted on their own,
so an unsafe record whose bounds also differ shows in both tallies.

Exact verdicts. Membership of :math:`x_c` in :math:`C` is first decided in floating point from
the residuals :math:`D_i x_c - g_i`; when the largest lies within ``max(tol, 1e-12)`` of zero the
float answer could hang on a rounding, and the verdict is taken in exact rational arithmetic
(:func:`nsguard_ref.projection.is_feasible_exact` on the reference's :math:`g`). Such records are
marked ``exact`` and listed in the report. A record within tol of :math:`x^\star` is ``agree``
even if it lies outside :math:`C` by at most tol (e.g. the correctly rounded float of a coupled
projection); the report counts those.

Replay. Records are replayed per episode in file order with the reference's
:class:`~nsguard_ref.guard.GuardState` (R1 coast/recovery); episodes may be interleaved. Steps
must increase within an episode; a record that does not is ``invalid`` and does not advance the
state. An invalid record never advances the state either.

Engines. The reference's answer comes from the reference guard (:class:`ReferenceEngine`, the
default) or, with ``engine="fast"``, from the vectorised fast guard (:class:`FastReplayer`), used
only once :func:`certify_fast` has shown it reproduces every conformance vector and the scripted
episodes to 1e-12 under the same parameters. Its answers feed the same classifier; any verdict
that a perturbation of :data:`FAST_MARGIN` could change (every exact boundary decision among
them), and any stretch where the fast projection failed, is re-decided by the reference, and a
sample of records is audited against it; so the classes do not depend on the engine. The fast
engine reads records by columns (:mod:`nsguard_ref.columnar`: no Scene object per record), and
any record that path cannot decide exactly is read by the reference reader, so invalid records
get the same verdicts and messages; robust agreements (no reported bounds, the command within
``tol - FAST_MARGIN`` of x*) are counted per episode stretch as an :class:`AgreeBlock`.

Work can be spread over processes (``jobs``): whole episodes go to one worker each, and the
mergeable :class:`Summary` makes the result independent of the split; an archive of many files
runs on Dask the same way (:mod:`nsguard_ref.archive`). Memory is bounded by the
per-episode states and fixed-size lists, not by the trace length.

Layout (the data flow, one module per stage):

- :mod:`~nsguard_ref.oracle.classify`: the reference's answer (:class:`Expected`), one record's
  verdict (:class:`RecordResult`) and the :class:`Classifier`;
- :mod:`~nsguard_ref.oracle.engines`: what computes the answer (:class:`ReferenceEngine`, the fast
  engine :class:`FastReplayer`, :class:`FastCandidate`);
- :mod:`~nsguard_ref.oracle.replay`: records in episode order (:class:`Replayer`);
- :mod:`~nsguard_ref.oracle.crosscheck`: the same classes for a live candidate guard over scenes
  (public as :mod:`nsguard_ref.testing.crosscheck`), :mod:`~nsguard_ref.oracle.episodes` the
  scripted episodes;
- :mod:`~nsguard_ref.oracle.certify`: the fast engine's certificate (:func:`certify_fast`: the
  conformance vectors and the scripted episodes);
- :mod:`~nsguard_ref.oracle.report`: aggregation (:class:`Summary`) and the :class:`Report`;
- :mod:`~nsguard_ref.oracle.checker`, :mod:`~nsguard_ref.oracle.check`,
  :mod:`~nsguard_ref.oracle.parallel`, :mod:`~nsguard_ref.oracle.progress`: checking a trace file
  (:func:`check_trace`), serially or over processes, with a progress bar;
- :mod:`~nsguard_ref.oracle.worst`: worst cases as replayable scenes (:func:`write_worst_cases`).

A candidate's answer is read by :func:`nsguard_ref.candidate.candidate_output`. This package
re-exports the public names of its modules; code inside it imports each name from the module
that defines it.
"""

from __future__ import annotations

from nsguard_ref.candidate import candidate_output
from nsguard_ref.oracle.certify import FastCertificate, certify_fast
from nsguard_ref.oracle.check import check_config, check_trace
from nsguard_ref.oracle.checker import CheckConfig, episode_of, make_checker
from nsguard_ref.oracle.classify import (
    CLASSES,
    COMMAND_CLASSES,
    DEFAULT_TOL,
    EXACT_BAND_MIN,
    Classifier,
    Expected,
    Mismatch,
    RecordClass,
    RecordResult,
)
from nsguard_ref.oracle.engines import (
    ENGINES,
    FAST_MARGIN,
    Engine,
    FastCandidate,
    FastReplayer,
    ReferenceEngine,
)
from nsguard_ref.oracle.progress import Progress
from nsguard_ref.oracle.replay import Replayer
from nsguard_ref.oracle.report import STREAM_ERROR_EXIT, AgreeBlock, Report, Summary
from nsguard_ref.oracle.worst import write_worst_cases

__all__ = [
    "CLASSES",
    "COMMAND_CLASSES",
    "DEFAULT_TOL",
    "ENGINES",
    "EXACT_BAND_MIN",
    "FAST_MARGIN",
    "STREAM_ERROR_EXIT",
    "AgreeBlock",
    "CheckConfig",
    "Classifier",
    "Engine",
    "Expected",
    "FastCandidate",
    "FastCertificate",
    "FastReplayer",
    "Mismatch",
    "Progress",
    "RecordClass",
    "RecordResult",
    "ReferenceEngine",
    "Replayer",
    "Report",
    "Summary",
    "candidate_output",
    "certify_fast",
    "check_config",
    "check_trace",
    "episode_of",
    "make_checker",
    "write_worst_cases",
]
