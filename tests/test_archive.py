"""An archive of trace files on a 2-worker Dask LocalCluster gives the single-trace report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nsguard_ref.archive import _plan, _scan, archive_files, check_archive
from nsguard_ref.cli import main
from nsguard_ref.errors import NsguardError
from nsguard_ref.oracle import check_trace
from nsguard_ref.trace import iter_files, iter_raw
from tests.test_oracle import comparable, mutant_trace


def _archive(tmp_path: Path) -> tuple[list[Path], Path]:
    """Three files cut from the mutant trace (the first file's episodes are its own, the others'
    run on over two files), plus
    an unreadable line and an out-of-order step; and the same records as one file."""
    src = mutant_trace(tmp_path / "all.jsonl")
    lines = [raw for _, raw in iter_raw(src)]
    n = len(lines)
    cuts = [lines[: n // 3], [*lines[n // 3:2 * n // 3], b"garbage"], lines[2 * n // 3 :]]
    cuts[0] = [raw.replace(b'"episode":"', b'"episode":"p0-') for raw in cuts[0]]  # part0's own
    cuts[2].insert(5, lines[2 * n // 3])  # a repeated step of an episode: invalid
    folder = tmp_path / "archive"
    folder.mkdir()
    files = []
    for k, body in enumerate(cuts):
        path = folder / f"part{k}.jsonl"
        path.write_bytes(b"\n".join(body) + b"\n")
        files.append(path)
    one = tmp_path / "one.jsonl"
    one.write_bytes(b"\n".join(b"\n".join(c) for c in cuts) + b"\n")
    return files, one


def test_a_three_file_archive_on_two_workers_gives_the_single_trace_report(tmp_path: Path) -> None:
    files, one = _archive(tmp_path)
    single = check_trace(one)
    archive = check_archive([tmp_path / "archive"], workers=2, processes=False)
    assert archive.files == tuple(str(f) for f in files)
    assert {k: v for k, v in comparable(archive.to_dict()).items() if k != "source"} == {
        k: v for k, v in comparable(single.to_dict()).items() if k != "source"
    }
    assert archive.exit_code == single.exit_code == 1
    bad = sum(single.summary.classes[c] for c in ("unsafe", "bound_mismatch", "conservative"))
    assert bad > 0 and single.summary.classes["invalid"] == 2, single.summary.classes
    assert [line for line, _ in iter_files(files)] == [line for line, _ in iter_raw(one)]
    parts = _plan([str(f) for f in files], [_scan(str(f)) for f in files], 2)
    assert sum(1 for p in parts if p.episodes is None and p.own) == 2  # part0 split in two
    assert [len(p.files) for p in parts if p.episodes is not None] == [2]  # shared by part1, part2


def test_the_cli_checks_a_glob_as_one_archive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _files, one = _archive(tmp_path)
    code = main(
        ["check", str(tmp_path / "archive" / "part*.jsonl"), "--json", "--worst-dir", str(tmp_path / "w")]
    )
    out = json.loads(capsys.readouterr().out)
    single = check_trace(one)
    assert code == 1 and out["classes"] == single.summary.classes
    assert out["worst"] == json.loads(json.dumps(single.to_dict()["worst"]))
    assert sorted(p.name for p in (tmp_path / "w").iterdir())  # worst cases replayed from the files


def test_an_archive_item_that_names_no_trace_is_refused(tmp_path: Path) -> None:
    with pytest.raises(NsguardError, match="names no trace file"):
        archive_files([tmp_path / "nothing*.jsonl"])
