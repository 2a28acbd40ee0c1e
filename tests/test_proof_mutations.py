"""The mutation suite of the proofs (``nsguard-ref prove --mutations``).

The fast tests drive the runner on a trivial stand-in package (a ``nsguard_ref`` whose ``prove``
reads one module and one spec file), so copying, applying, the child's isolation check, the
verdicts, the score and the reports are exercised without z3. The slow test runs the shipped
suite against the real prove.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from nsguard_ref.cli import main
from nsguard_ref.cli import prove as prove_cli
from nsguard_ref.obligations import Result
from nsguard_ref.obligations import mutations as mut

# ------------------------------------------------------------------------------ a stand-in package

_CLI = """
import json
import sys

from nsguard_ref import verdict
from nsguard_ref._resources import spec_path


def main(argv):
    assert argv[:2] == ["prove", "--json"], argv
    status = verdict.STATUS
    if "unsafe = true" in spec_path("params.toml").read_text():
        status = "counterexample"
    print("fake prove", argv[2:], file=sys.stderr)
    print(json.dumps([
        {"name": "fake.range", "profile": "paper", "status": "proved"},
        {"name": "fake.check", "profile": "sampled", "status": status, "reason": "from the stand-in"},
    ]))
    return 0 if status in ("proved", "finding") else 1
"""

_RESOURCES_CHECKOUT = """
import pathlib


def spec_path(name):
    return pathlib.Path(__file__).resolve().parents[1] / "spec" / name
"""

_RESOURCES_INSTALLED = """
import pathlib


def spec_path(name):
    return pathlib.Path(__file__).resolve().parent / "_data" / "spec" / name
"""


def _stand_in(root: Path, *, installed: bool = False, resources: str | None = None) -> mut.Layout:
    pkg = root / "nsguard_ref"
    (pkg / "cli").mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""stand-in"""\n')
    (pkg / "verdict.py").write_text('# the stand-in obligation\nSTATUS = "proved"\n')
    (pkg / "cli" / "__init__.py").write_text(_CLI)
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "stale.cpython-311.pyc").write_bytes(b"not byte code")
    text = resources if resources is not None else _RESOURCES_INSTALLED if installed else _RESOURCES_CHECKOUT
    (pkg / "_resources.py").write_text(text)
    spec = pkg / "_data" / "spec" if installed else root / "spec"
    spec.mkdir(parents=True)
    (spec / "params.toml").write_text("safe = true\n")
    (spec / "rules.toml").write_text("rows = 0\n")
    return mut.Layout(pkg, spec)


def _m(name: str, file: str, find: str, replace: str, expect: str | None = None) -> mut.Mutation:
    return mut.Mutation(name, file, find, replace, f"what {name} breaks", expect)


CAUGHT = _m("fake.caught", "nsguard_ref/verdict.py", 'STATUS = "proved"', 'STATUS = "undefined"')
SPEC = _m("fake.spec", "spec/params.toml", "safe = true", "unsafe = true")
CRASH = _m("fake.crash", "nsguard_ref/verdict.py", 'STATUS = "proved"', 'raise RuntimeError("boom")')
UNCAUGHT = _m("fake.uncaught", "nsguard_ref/verdict.py", "# the stand-in", "# a harmless")
EXPECTED = _m("fake.expected", "nsguard_ref/verdict.py", "obligation", "comment", expect="only a comment")


def _write_catalogue(path: Path, body: str) -> Path:
    path.write_text("schema_version = 1\n" + textwrap.dedent(body))
    return path


# ------------------------------------------------------------------------------ the catalogue


def test_the_shipped_catalogue_has_enough_one_line_mutations_of_the_guard() -> None:
    ms = mut.load()
    assert len(ms) >= 16
    assert len({m.name for m in ms}) == len(ms)
    proof_side = ("nsguard_ref/obligations/", "nsguard_ref/cli/", "tests/")
    for m in ms:
        assert m.file.startswith(("nsguard_ref/", "spec/")) and not m.file.startswith(proof_side), m.name
        assert "\n" not in m.find and "\n" not in m.replace, f"{m.name} is not a one-line mutation"
        assert m.why and "\n" not in m.why


def test_every_shipped_find_matches_exactly_once_in_the_tree() -> None:
    """Fails (listing each) when an edit moves a mutation's text: update mutations.toml with it."""
    mut.check(mut.load())


def test_the_catalogue_ships_inside_the_package() -> None:
    import nsguard_ref

    assert Path(nsguard_ref.__file__).parent in mut.CATALOGUE_FILE.parents
    assert mut.CATALOGUE_FILE.is_file()


def test_load_reads_optional_expect_uncaught(tmp_path: Path) -> None:
    path = _write_catalogue(
        tmp_path / "m.toml",
        """
        [[mutation]]
        name = "a"
        file = "nsguard_ref/x.py"
        find = 'x = 1'
        replace = 'x = 2'
        why = "x is wrong"
        expect_uncaught = "x is never read"
        """,
    )
    (m,) = mut.load(path)
    assert m == mut.Mutation("a", "nsguard_ref/x.py", "x = 1", "x = 2", "x is wrong", "x is never read")


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ('name = "a"\nfile = "nsguard_ref/x.py"\nfind = "x"\nreplace = "y"', "`why` must be"),
        ('name = "a"\nfile = "nsguard_ref/x.py"\nfind = ""\nreplace = "y"\nwhy = "w"', "`find` must be"),
        (
            'name = "a"\nfile = "docs/x.md"\nfind = "x"\nreplace = "y"\nwhy = "w"',
            "under nsguard_ref/ or spec/",
        ),
        ('name = "a"\nfile = "spec/../x"\nfind = "x"\nreplace = "y"\nwhy = "w"', "no '..'"),
        ('name = "a"\nfile = "spec/x"\nfind = "x"\nreplace = "x"\nwhy = "w"', "nothing is mutated"),
        (
            'name = "a"\nfile = "spec/x"\nfind = "x"\nreplace = "y"\nwhy = "w"\nwhere = 1',
            "unknown key(s) where",
        ),
        ('name = "a"\nfile = "spec/x"\nfind = "x"\nreplace = "y"\nwhy = "w"\nexpect_uncaught = ""', "reason"),
    ],
)
def test_load_rejects_a_malformed_entry_naming_it(tmp_path: Path, entry: str, message: str) -> None:
    path = _write_catalogue(tmp_path / "m.toml", "[[mutation]]\n" + entry + "\n")
    with pytest.raises(mut.MutationError, match="mutation") as info:
        mut.load(path)
    assert message in str(info.value)


def test_load_rejects_a_duplicated_name(tmp_path: Path) -> None:
    one = '[[mutation]]\nname = "a"\nfile = "spec/x"\nfind = "x"\nreplace = "y"\nwhy = "w"\n'
    with pytest.raises(mut.MutationError, match="'a' is used twice"):
        mut.load(_write_catalogue(tmp_path / "m.toml", one + one))


def test_select_by_glob() -> None:
    ms = (CAUGHT, SPEC, CRASH)
    assert mut.select(ms, "fake.c*") == (CAUGHT, CRASH)
    assert mut.select(ms, None) == ms
    with pytest.raises(mut.MutationError, match="no mutation matches"):
        mut.select(ms, "r9.*")


# ------------------------------------------------------------------------------ find / apply / copy


def test_find_must_occur_exactly_once(tmp_path: Path) -> None:
    layout = _stand_in(tmp_path)
    (layout.package_dir / "twice.py").write_text("a = 1\na = 1\n")
    twice = _m("fake.twice", "nsguard_ref/twice.py", "a = 1", "a = 2")
    absent = _m("fake.absent", "nsguard_ref/verdict.py", "no such text", "x")
    missing = _m("fake.missing", "nsguard_ref/nope.py", "x", "y")
    for m, what in ((twice, "occurs 2 times"), (absent, "occurs 0 times"), (missing, "does not exist")):
        with pytest.raises(mut.MutationError, match=f"mutation '{m.name}'.*{what}"):
            mut.apply(m, layout)
    with pytest.raises(mut.MutationError) as info:
        mut.check([CAUGHT, twice, absent, missing], layout)
    lines = str(info.value).splitlines()
    assert lines[0] == "3 mutation(s) no longer apply:"
    assert [ln.split("'")[1] for ln in lines[1:]] == ["fake.twice", "fake.absent", "fake.missing"]
    assert (layout.package_dir / "twice.py").read_text() == "a = 1\na = 1\n"
    mut.check([CAUGHT, SPEC], layout)


def test_apply_replaces_the_one_occurrence(tmp_path: Path) -> None:
    layout = _stand_in(tmp_path)
    mut.apply(CAUGHT, layout)
    assert (
        layout.package_dir / "verdict.py"
    ).read_text() == '# the stand-in obligation\nSTATUS = "undefined"\n'


@pytest.mark.parametrize("installed", [False, True])
def test_copy_takes_the_package_and_its_spec_without_byte_code(tmp_path: Path, installed: bool) -> None:
    source = _stand_in(tmp_path / "src", installed=installed)
    copy = mut.copy_sources(source, tmp_path / "dst")
    assert copy.installed is installed
    assert copy.root == tmp_path / "dst"
    assert copy.path("spec/params.toml").read_text() == "safe = true\n"
    assert copy.path("nsguard_ref/verdict.py").is_file()
    assert not (copy.package_dir / "__pycache__").exists()
    mut.apply(SPEC, copy)
    assert source.path("spec/params.toml").read_text() == "safe = true\n"  # the source is untouched
    expected_spec = tmp_path / "dst" / ("nsguard_ref/_data/spec" if installed else "spec")
    assert copy.spec_dir == expected_spec


def test_the_running_package_layout_names_real_files() -> None:
    layout = mut.current_layout()
    assert layout.path("spec/rules.toml").is_file()
    assert layout.path("nsguard_ref/projection.py").is_file()


# ------------------------------------------------------------------------------ running mutants


def test_a_suite_on_the_stand_in_classifies_every_kind(tmp_path: Path) -> None:
    source = _stand_in(tmp_path / "src")
    seen: list[tuple[str, int, int]] = []
    outcomes = mut.run_suite(
        [CAUGHT, SPEC, CRASH, UNCAUGHT, EXPECTED],
        jobs=2,
        prove_args=["--profile", "sampled"],
        source=source,
        progress=lambda o, done, total: seen.append((o.mutation.name, done, total)),
    )
    by = {o.mutation.name: o for o in outcomes}
    assert [o.mutation.name for o in outcomes] == [
        "fake.caught",
        "fake.spec",
        "fake.crash",
        "fake.uncaught",
        "fake.expected",
    ]
    assert sorted(done for _, done, _ in seen) == [1, 2, 3, 4, 5] and {t for *_, t in seen} == {5}

    caught = by["fake.caught"]
    assert (caught.kind, caught.caught, caught.status) == ("caught", True, "undefined")
    assert caught.first == mut.Failure("fake.check", "sampled", "undefined", "from the stand-in")
    assert by["fake.spec"].status == "counterexample"
    crash = by["fake.crash"]
    assert (crash.kind, crash.caught, crash.status, crash.first) == ("crash", True, "crash", None)
    assert "RuntimeError: boom" in crash.detail
    assert (by["fake.uncaught"].kind, by["fake.uncaught"].caught) == ("uncaught", False)
    assert by["fake.expected"].kind == "uncaught" and not by["fake.expected"].stale
    # the originals are untouched
    assert (
        source.path("nsguard_ref/verdict.py").read_text() == '# the stand-in obligation\nSTATUS = "proved"\n'
    )

    score = mut.score(outcomes)
    assert (score.total, score.by_obligation, score.by_crash, score.uncaught, score.expected_uncaught) == (
        5,
        2,
        1,
        2,
        1,
    )
    assert not score.ok

    text = mut.table(outcomes)
    assert "caught 2 of 5 (40.0%) by an obligation (required 90%)" in text
    assert "1 more only by crashing" in text and "2 not caught (1 expected)" in text
    row = {ln.split()[0]: ln for ln in text.splitlines()[1:6]}
    assert row["fake.caught"].split()[1] == "yes" and "fake.check@sampled undefined" in row["fake.caught"]
    assert row["fake.crash"].split()[1] == "crash" and "RuntimeError: boom" in row["fake.crash"]
    assert row["fake.uncaught"].split()[1] == "NO" and "what fake.uncaught breaks" in row["fake.uncaught"]
    assert "expected: only a comment" in row["fake.expected"]

    rows = json.loads(json.dumps(mut.to_json(outcomes)))
    assert [(r["name"], r["caught"], r["obligation"]) for r in rows] == [
        ("fake.caught", True, "fake.check"),
        ("fake.spec", True, "fake.check"),
        ("fake.crash", True, None),
        ("fake.uncaught", False, None),
        ("fake.expected", False, None),
    ]
    assert rows[0]["profile"] == "sampled" and rows[0]["status"] == "undefined" and rows[2]["kind"] == "crash"


def test_the_installed_layout_mutates_the_spec_inside_the_package(tmp_path: Path) -> None:
    source = _stand_in(tmp_path / "src", installed=True)
    (outcome,) = mut.run_suite([SPEC], jobs=1, source=source)
    assert outcome.kind == "caught" and outcome.status == "counterexample"


def test_a_caught_expected_uncaught_mutation_is_stale(tmp_path: Path) -> None:
    stale = _m("fake.stale", "nsguard_ref/verdict.py", 'STATUS = "proved"', 'STATUS = "vacuous"', "said safe")
    outcomes = mut.run_suite([stale, CAUGHT], jobs=1, source=_stand_in(tmp_path))
    assert outcomes[0].stale and mut.score(outcomes).stale == ("fake.stale",)
    assert not mut.score(outcomes).ok
    assert "STALE expect_uncaught: said safe" in mut.table(outcomes)


def test_a_score_at_the_threshold_passes() -> None:
    caught = [mut.Outcome(CAUGHT, "caught", (mut.Failure("o", "paper", "counterexample"),))] * 9
    outcomes = [*caught, mut.Outcome(EXPECTED, "uncaught")]
    assert mut.score(outcomes).ratio == pytest.approx(0.9) and mut.score(outcomes).ok
    crashed = [*caught[:8], mut.Outcome(CRASH, "crash", (), "boom"), mut.Outcome(EXPECTED, "uncaught")]
    assert not mut.score(crashed).ok  # a crash does not count toward the score


def test_a_red_baseline_stops_the_suite(tmp_path: Path) -> None:
    source = _stand_in(tmp_path)
    source.path("nsguard_ref/verdict.py").write_text('# the stand-in obligation\nSTATUS = "unknown"\n')
    with pytest.raises(mut.MutationError, match=r"baseline: .*fake\.check@sampled is unknown"):
        mut.run_suite([UNCAUGHT], source=source)


def test_a_child_that_would_read_another_spec_fails_loudly(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "params.toml").write_text("safe = true\n")
    (elsewhere / "rules.toml").write_text("")
    resources = (
        f"import pathlib\n\ndef spec_path(name):\n    return pathlib.Path({str(elsewhere)!r}) / name\n"
    )
    source = _stand_in(tmp_path / "src", resources=resources)
    with pytest.raises(mut.MutationError, match="not from the copy"):
        mut.run_suite([CAUGHT], source=source)


def test_a_find_that_stops_matching_mid_run_is_reported_not_run(tmp_path: Path) -> None:
    source = _stand_in(tmp_path)
    moved = _m("fake.moved", "nsguard_ref/verdict.py", "STATUS = 'proved'", "x")
    outcome = mut.run_one(moved, source)
    assert outcome.kind == "find_mismatch" and not outcome.caught
    assert "mutation 'fake.moved'" in outcome.detail
    assert mut.score([outcome]).mismatched == ("fake.moved",)


# ------------------------------------------------------------------------------ the CLI


def test_prove_mutations_reports_a_stale_find_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write_catalogue(
        tmp_path / "m.toml",
        """
        [[mutation]]
        name = "r9.gone"
        file = "nsguard_ref/projection.py"
        find = 'this text is not in the projection'
        replace = 'x'
        why = "nothing"
        """,
    )
    assert main(["prove", "--mutations", str(path)]) == 2
    err = capsys.readouterr().err
    assert "mutation 'r9.gone'" in err and "occurs 0 times in nsguard_ref/projection.py" in err


def test_prove_mutations_rejects_report_flags_and_unmatched_globs(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["prove", "--mutations", "--junit", "j.xml"]) == 2
    assert "--junit does not apply to --mutations" in capsys.readouterr().err
    assert main(["prove", "--mutations", "--only-mutation", "r9.*"]) == 2
    assert "no mutation matches 'r9.*'" in capsys.readouterr().err
    assert main(["prove", "--jobs", "3"]) == 2
    assert "--jobs applies only with --mutations" in capsys.readouterr().err


def test_fail_fast_stops_at_the_first_result_that_is_not_ok(monkeypatch: pytest.MonkeyPatch) -> None:
    results = [
        Result("a", "paper", "proved", 0.0, "full"),
        Result("b", "paper", "finding", 0.0, "full"),
        Result("c", "paper", "unknown", 0.0, "full"),
        Result("d", "paper", "counterexample", 0.0, "full"),
    ]

    def fake_run(pairs: object, progress: object = None) -> list[Result]:
        assert callable(progress)
        for r in results:
            progress(r)
        return results

    monkeypatch.setattr(prove_cli, "run_obligations", fake_run)
    done, stopped = prove_cli._discharge([], fail_fast=True)
    assert stopped and [r.name for r in done] == ["a", "b", "c"]
    done, stopped = prove_cli._discharge([], fail_fast=False)
    assert not stopped and [r.name for r in done] == ["a", "b", "c", "d"]


def test_prove_fail_fast_on_a_green_selection_runs_everything(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["prove", "--profile", "paper", "--only", "range.coll", "--fail-fast", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(r["name"], r["status"]) for r in out] == [("range.coll", "proved")]


# ------------------------------------------------------------------------------ the real suite


@pytest.mark.slow
def test_prove_catches_at_least_90_percent_of_the_shipped_mutations() -> None:
    """Issue 10 point 3: ``prove`` alone must fail on >= 90% of >= 15 guard-side mutations."""
    ms = mut.load()
    outcomes = mut.run_suite(ms, jobs=2, progress=lambda o, d, t: print(mut.progress_line(o, d, t)))
    text = mut.table(outcomes)
    print(text)
    score = mut.score(outcomes)
    assert score.total >= 15
    assert not score.mismatched and not score.stale, text
    assert score.ratio >= mut.MIN_SCORE, text
