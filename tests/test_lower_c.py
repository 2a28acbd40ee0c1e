"""The C lowering: drift-free, compiles with the system ``cc``, and agrees with the numeric lowering.

Every derivation result and every variant of every rule composition is generated as C99
(``spec/c/nsguard_lowered.{h,c}``) from the same sympy objects the ``math``/numpy lowering uses,
with the same square-root merging. Compiled with ``-ffp-contract=off`` against the same C library,
both call the same ``sqrt``/``pow`` on the same operands in the same order, so the values are
expected to be *bit-identical*; the tests compare them exactly.
"""

from __future__ import annotations

import ctypes
import math
import random
from pathlib import Path

import pytest
import sympy as sp

from nsguard_ref.cbuild import compile_c, find_cc
from nsguard_ref.derivations.compositions import BUILDERS
from nsguard_ref.lower import c as lower_c
from nsguard_ref.lower.numeric import lower_composition, lower_expr
from nsguard_ref.params import PROFILES, Params, load_params


def test_generated_c_is_up_to_date() -> None:
    """Regenerating spec/c into a temporary folder gives the checked-in files (else: `nsguard-ref cgen`)."""
    diff = lower_c.check_drift()
    assert not diff, "".join(diff[:80])


def test_generated_files_say_do_not_edit() -> None:
    for name in (lower_c.HEADER, lower_c.SOURCE):
        head = (lower_c.output_dir() / name).read_text(encoding="utf-8")[:400]
        assert "Generated from" in head and "Do not edit" in head


def test_drift_check_names_the_command(tmp_path: Path) -> None:
    lower_c.write(tmp_path)
    (tmp_path / lower_c.SOURCE).write_text("/* edited by hand */\n", encoding="utf-8")
    diff = lower_c.check_drift(tmp_path)
    assert diff and lower_c.REGENERATE in diff[-1]


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    find_cc()
    out = tmp_path_factory.mktemp("lowered") / "liblowered.so"
    folder = lower_c.output_dir()
    compile_c([folder / lower_c.SOURCE], out, include=[folder], shared=True)
    return ctypes.CDLL(str(out))


class CParams(ctypes.Structure):
    _fields_ = [
        (f.name, ctypes.c_double if f.ctype == "double" else ctypes.c_int) for f in lower_c.PARAM_FIELDS
    ]


def c_params(params: Params) -> CParams:
    out = CParams()
    for f in lower_c.PARAM_FIELDS:
        value = getattr(params, f.name)
        if f.name == "r1_distance":
            value = ("paper", "rss").index(value)
        elif f.name == "r1_throttle_block":
            value = ("paper", "stopping_distance").index(value)
        setattr(out, f.name, value)
    return out


def _draw(sym: sp.Symbol, rng: random.Random) -> float:
    """A value the symbol's assumptions allow, sometimes an exact edge (0, a small integer)."""
    if rng.random() < 0.1:
        return rng.choice((0.0, 1.0, 2.0)) if not sym.is_positive else rng.choice((1.0, 2.0, 0.5))
    if sym.is_positive:
        return rng.uniform(0.05, 15.0)
    if sym.is_nonnegative:
        return rng.uniform(0.0, 40.0)
    return rng.uniform(-40.0, 40.0)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.parametrize("fn", lower_c.derivation_functions(), ids=lambda f: f.key)
def test_derivation_result_is_bit_identical_to_the_numeric_lowering(
    fn: lower_c.CFunction, lib: ctypes.CDLL
) -> None:
    cfun = getattr(lib, fn.name)
    cfun.restype = ctypes.c_double
    cfun.argtypes = [ctypes.c_double] * len(fn.args)
    py = lower_expr(fn.key, fn.expr, fn.args)
    rng = random.Random(fn.key)
    for _ in range(400):
        values = [_draw(a, rng) for a in fn.args]
        with_c = cfun(*values)
        try:
            with_py = py.scalar(*values)
        except ZeroDivisionError:  # Python raises where IEEE division gives inf (s_max_printed at v = 0)
            continue
        assert _same(with_c, with_py), (fn.key, values, with_c, with_py)


def test_known_answer_v_allow(lib: ctypes.CDLL) -> None:
    """Eq. 7 inverted, static obstacle: 0.3 v + v²/8 = 24.5 ⇒ v = −1.2 + √(1.44 + 196) = 12.8513 m/s."""
    f = lib.nsg_rss_v_allow
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double] * 5
    assert f(4.0, 8.0, 0.3, 24.5, 0.0) == pytest.approx(-1.2 + math.sqrt(1.44 + 196.0), abs=1e-12)


def test_s_max_singularity_is_one_at_standstill(lib: ctypes.CDLL) -> None:
    """At v = 0 the bicycle cap A·L/(g_s v²) is unbounded: the lowered piecewise returns exactly 1."""
    f = lib.nsg_bicycle_s_max
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double] * 5
    assert f(4.0, 1.327, 0.36848, 0.1, 0.0) == 1.0
    assert f(4.0, 1.327, 0.36848, 0.1, 5e-324) == 1.0


def _variants() -> list[tuple[str, lower_c.CVariant]]:
    return [(rule, v) for rule in BUILDERS for v in lower_c.rule_variants(rule)]


def _input(name: str, rng: random.Random) -> float:
    if name in ("gap_path", "stop_line", "x_ped"):
        return rng.choice((rng.uniform(-5.0, 80.0), 1.5, 0.0, -2.0, 4.0))
    if name == "v_obs":
        return rng.uniform(-20.0, 20.0)
    if name == "P":
        return rng.choice((0.0, 1.0, rng.random()))
    if name == "L":
        return rng.uniform(1.0, 5.0)
    if name in ("y_ped", "v_toward"):
        return rng.uniform(-8.0, 8.0)
    return rng.choice((0.0, rng.uniform(0.0, 40.0)))  # speeds


@pytest.mark.parametrize(("rule", "variant"), _variants(), ids=lambda x: x if isinstance(x, str) else x.name)
def test_composition_variant_is_bit_identical_to_the_numeric_lowering(
    rule: str, variant: lower_c.CVariant, lib: ctypes.CDLL
) -> None:
    fields = lower_c.stage_fields(lower_c.rule_variants(rule))

    class Stages(ctypes.Structure):
        _fields_ = [(n, ctypes.c_int if t == "int" else ctypes.c_double) for n, t, _ in fields]

    comp = variant.composition
    for entry in ("dispatcher", "variant"):
        cfun = getattr(lib, f"nsg_{rule.lower()}" if entry == "dispatcher" else variant.name)
        cfun.restype = None
        cfun.argtypes = [
            ctypes.POINTER(CParams),
            *([ctypes.c_double] * len(comp.inputs)),
            ctypes.POINTER(Stages),
        ]
        for profile in PROFILES:
            params = load_params(profile)
            params = params.replace(**dict(variant.choices))  # the choices that select this variant
            bound = lower_composition(comp).bind(params)
            cp = c_params(params)
            rng = random.Random(f"{variant.name}/{profile}/{entry}")
            for _ in range(300):
                values = [_input(q.name, rng) for q in comp.inputs]
                out = Stages()
                cfun(ctypes.byref(cp), *values, ctypes.byref(out))
                want = bound.scalar(*values, inward=False)  # C has no inward rounding of the cap
                for st in comp.stages:
                    got = getattr(out, st.name)
                    exp = want[st.name]
                    if st.condition:
                        assert bool(got) == bool(exp), (variant.name, st.name, values)
                    else:
                        assert _same(got, float(exp)), (variant.name, profile, st.name, values, got, exp)


def test_cgen_check_passes_on_the_checked_in_files(capsys: pytest.CaptureFixture[str]) -> None:
    """``nsguard-ref cgen --check`` is the CLI face of the drift test (exit 0: up to date)."""
    import argparse

    from nsguard_ref.cli import cgen

    parser = argparse.ArgumentParser()
    cgen.add_arguments(parser)
    assert cgen.run(parser.parse_args(["--check"])) == 0
    assert "up to date" in capsys.readouterr().out
