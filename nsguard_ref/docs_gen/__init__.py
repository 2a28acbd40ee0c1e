"""The generated documentation: ``nsguard-ref docs [--out DIR] [--check]``.

Everything under ``docs/`` that states a fact about the code is generated from the code, so the
page cannot drift from it:

- ``derivations.md`` — the paper's §3 equations (Eqs. 1–11), each rendered from where it lives
  in the code (a derivation step, the rules table, the bound names) and linked to the code that
  implements it; then every derivation of :data:`nsguard_ref.derivations.DERIVATIONS` step by
  step, in LaTeX from :func:`nsguard_ref.lower.latex.step_latex`, with its quantities and the
  generated functions that lower it;
- ``parameters.md`` — every parameter of every profile: value, unit, valid range, provenance
  (:func:`~nsguard_ref.params.parameter_info`, :func:`~nsguard_ref.params.load_params`);
- ``fidelity.md`` — the paper-fidelity table
  (:data:`~nsguard_ref.docs_gen.fidelity_data.FIDELITY`): each equation of §3, each line of
  Algorithm 1, each rule of Table 1 and each sub-step of R1, with its code and its tests;
- ``examples.md`` and ``figures/<scene>.svg`` — the (u, s) picture (:mod:`nsguard_ref.plot.model`)
  of every scene in ``examples/scenes/``, with the documented outcome; then the timeline
  (:mod:`nsguard_ref.plot.timeline`) of each episode of
  :data:`~nsguard_ref.docs_gen.examples_page.TIMELINES` from the bundled traces in
  ``examples/traces/``, ``figures/timeline-<trace>-<episode>.svg``;
- ``figures/architecture.svg`` — the data-flow diagram of
  :data:`~nsguard_ref.docs_gen.architecture.ARCHITECTURE`;
- ``evaluation.md`` and ``figures/evaluation.svg`` — the closed-loop tables, intervals and figure
  from the recorded runs in ``docs/evaluation-record.json`` (:mod:`nsguard_ref.evaluation_doc`).

Every generated Markdown file starts with :data:`~nsguard_ref.docs_gen.common.HEADER`. When
:mod:`nsguard_ref.obligations` is importable and offers a catalogue (see
:func:`~nsguard_ref.docs_gen.obligation_links.obligation_index`), the equations and the fidelity
table gain an "obligations" column; otherwise that column is left out.

Drift check (:func:`~nsguard_ref.docs_gen.build.check`): regenerate into a temporary folder and
compare. Markdown must match byte for byte. A figure is compared by the data it plots — the
picture's numbers stored in the SVG's description (polygon of C, constraint lines, commands,
labels) — and, when the checked-in file was drawn by the same matplotlib version, byte for byte as
well (SVG output is deterministic: fixed hash salt, no date). A newer matplotlib that only renders
differently therefore does not fail the check; any change in what a figure shows does.

The package keeps generation apart from its data: ``common`` (header, errors, code references),
``paper_equations`` and ``fidelity_data`` (the tables), ``obligation_links`` (which obligations
are about which paper item), ``sources`` (what one run reads), one module per page
(``derivations_page``, ``parameters_page``, ``proofs_page``, ``fidelity``, ``examples_page``,
``architecture``) and ``build`` (generate, check, write). Every name below is importable from
``nsguard_ref.docs_gen`` itself.
"""

from __future__ import annotations

from nsguard_ref.docs_gen.architecture import ARCH_EDGES, ARCHITECTURE, ArchNode, module_present
from nsguard_ref.docs_gen.build import DocsCheck, check, declared_link_problems, generate, write
from nsguard_ref.docs_gen.common import HEADER, PARTS, REGENERATE, DocsError, default_docs_dir, resolve
from nsguard_ref.docs_gen.derivations_page import DERIVATION_COVERS, render_derivations
from nsguard_ref.docs_gen.examples_page import TIMELINES, ExampleEntry, read_examples_index, read_figure_meta
from nsguard_ref.docs_gen.fidelity import FidelityRow, fidelity_problems, has_test, render_fidelity
from nsguard_ref.docs_gen.fidelity_data import FIDELITY, RULE_TESTS
from nsguard_ref.docs_gen.obligation_links import (
    ObligationIndex,
    composition_derivations,
    link_problems,
    obligation_index,
)
from nsguard_ref.docs_gen.paper_equations import PAPER_EQUATIONS, PaperEquation
from nsguard_ref.docs_gen.parameters_page import render_parameters
from nsguard_ref.docs_gen.proofs_page import render_proofs
from nsguard_ref.docs_gen.sources import DocSources

__all__ = [
    "ARCHITECTURE",
    "ARCH_EDGES",
    "DERIVATION_COVERS",
    "FIDELITY",
    "HEADER",
    "PAPER_EQUATIONS",
    "PARTS",
    "REGENERATE",
    "RULE_TESTS",
    "TIMELINES",
    "ArchNode",
    "DocSources",
    "DocsCheck",
    "DocsError",
    "ExampleEntry",
    "FidelityRow",
    "ObligationIndex",
    "PaperEquation",
    "check",
    "composition_derivations",
    "declared_link_problems",
    "default_docs_dir",
    "fidelity_problems",
    "generate",
    "has_test",
    "link_problems",
    "module_present",
    "obligation_index",
    "read_examples_index",
    "read_figure_meta",
    "render_derivations",
    "render_fidelity",
    "render_parameters",
    "render_proofs",
    "resolve",
    "write",
]
