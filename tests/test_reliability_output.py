"""Output folders: a run replaces only an earlier result or an empty folder, checks where it writes before any
work, takes a lock, cleans what killed runs left, and gives its folders the umask's permissions."""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from hhv_nlp.cli import main
from hhv_nlp.output_folder import MARKER, lock_path
from hhv_nlp.results import Results, write_results

CONV = "name: p\ntask: simulate\npowertrain: conventional\ncycle: c.csv\n"
# a benchmark NLP: its progress lines show whether anything was solved before a bad output was refused
BENCH = "name: b\ntask: benchmark\npowertrain: hybrid\ncycle: c.csv\nsoc:\n  initial: 0.3\n"


@pytest.fixture
def work(tmp_path: Path) -> Path:
    """A folder with a problem, its cycle and a user's own file, as a user keeps them."""
    d = tmp_path / "d"
    d.mkdir()
    (d / "c.csv").write_text("time_s,speed_mps\n" + "".join(f"{t},{min(t, 20 - t, 8) * 0.8:.3f}\n"
                                                             for t in range(21)))
    (d / "p.yaml").write_text(CONV)
    (d / "b.yaml").write_text(BENCH)
    (d / "notes.txt").write_text("mine\n")
    return d


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _refused(capsys, args: list[str], words: str) -> None:
    assert main(args) == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and words in err, err
    assert "benchmark NLP" not in cap.out  # refused before anything was solved


def test_out_never_replaces_the_problems_own_folder(work, capsys):
    before = _snapshot(work)
    _refused(capsys, ["solve", str(work / "p.yaml"), "--out", str(work)], "holds p.yaml")
    _refused(capsys, ["solve", str(work / "b.yaml"), "--out", str(work)], "holds b.yaml")
    assert _snapshot(work) == before


def test_out_never_replaces_a_folder_of_other_files(work, tmp_path, capsys):
    other = tmp_path / "mine"
    other.mkdir()
    (other / "thesis.tex").write_text("x")
    _refused(capsys, ["solve", str(work / "b.yaml"), "--out", str(other)], "holds no hhv_nlp result")
    assert (other / "thesis.tex").read_text() == "x"
    _refused(capsys, ["compare", str(work), str(work), "--out", str(other)], "holds no hhv_nlp result")
    assert sorted(p.name for p in other.iterdir()) == ["thesis.tex"]


def test_out_replaces_an_empty_folder_and_an_earlier_result(work, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    assert main(["solve", str(work / "p.yaml"), "--out", str(out), "--quiet"]) == 0
    assert (out / MARKER).is_file() and (out / "summary.json").is_file()
    (out / "stray.txt").write_text("left in a results folder")
    assert main(["solve", str(work / "p.yaml"), "--out", str(out), "--quiet"]) == 0
    assert not (out / "stray.txt").exists()  # a results folder is replaced whole, as documented
    assert main(["compare", str(out), str(out), "--out", str(tmp_path / "cmp")]) == 0
    assert (tmp_path / "cmp" / MARKER).is_file()
    capsys.readouterr()


@pytest.mark.parametrize("out, words", [
    ("", "empty string"),
    (".", "not a folder a run may replace"),
    ("a" * 300, "at most 223"),
    ("x\x00y", "NUL"),
])
def test_bad_output_names(work, capsys, monkeypatch, out, words):
    monkeypatch.chdir(work)
    before = _snapshot(work)
    _refused(capsys, ["solve", "b.yaml", "--out", out], words)
    assert _snapshot(work) == before


def test_out_inside_a_file_and_unwritable(work, tmp_path, capsys, monkeypatch):
    (tmp_path / "f").write_text("x")
    _refused(capsys, ["solve", str(work / "b.yaml"), "--out", str(tmp_path / "f" / "out")], "is a file")
    _refused(capsys, ["solve", str(work / "b.yaml"), "--out", str(tmp_path / "f")], "is not a folder")
    _refused(capsys, ["compare", str(work), str(work), "--out", str(tmp_path / "f")], "is not a folder")
    assert not list(tmp_path.glob(".f.tmp-*"))
    # the session runs as root, for whom every folder is writable: the check is what is tested here
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    _refused(capsys, ["solve", str(work / "b.yaml"), "--out", str(tmp_path / "new")], "no permission to write")


def test_a_name_cannot_escape_results(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    (work / "e.yaml").write_text(CONV.replace("name: p", "name: ../../escaped"))
    _refused(capsys, ["solve", "e.yaml"], "key 'name': expected a plain name")
    assert not (work.parent.parent / "escaped").exists()


def test_stale_temporary_folders_and_lock_are_cleaned(work, tmp_path, capsys):
    out = tmp_path / "out"
    for stale in (f".out.tmp-{2**22 + 7}-abc", f".out.old-{2**22 + 7}"):
        (tmp_path / stale).mkdir()
        (tmp_path / stale / "summary.json").write_text("{}")
    lock_path(out).write_text(f"{2**22 + 7}\n")  # a run that was killed: no such process
    assert main(["solve", str(work / "p.yaml"), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "out"]
    capsys.readouterr()


def test_a_second_run_on_a_locked_folder_is_refused(work, tmp_path, capsys):
    out = tmp_path / "out"
    code = ("import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_CREAT | os.O_RDWR); "
            "fcntl.flock(fd, fcntl.LOCK_EX); os.write(fd, str(os.getpid()).encode()); print('held', flush=True); "
            "time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(lock_path(out))], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"  # another process holds the lock, as a run does
        _refused(capsys, ["solve", str(work / "p.yaml"), "--out", str(out)],
                 f"being written by another hhv-nlp run (process {holder.pid})")
        assert not out.exists() and lock_path(out).exists()
    finally:
        holder.kill()
        holder.wait()
    assert main(["solve", str(work / "p.yaml"), "--out", str(out), "--quiet"]) == 0  # its lock died with it
    capsys.readouterr()


def test_only_this_programs_own_leftovers_are_removed(work, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mine = tmp_path / ".mydata.old-v1"
    mine.mkdir()
    (mine / "f").write_text("x")
    for name in ("*", "res[1]"):  # names that would be patterns, were they not matched exactly
        (tmp_path / ".res1.tmp-9-abc").mkdir(exist_ok=True)
        assert main(["solve", str(work / "p.yaml"), "--out", name, "--quiet"]) == 0
        assert (mine / "f").read_text() == "x" and (tmp_path / ".res1.tmp-9-abc").is_dir()
    capsys.readouterr()


def test_symbolic_link_loop_and_long_names_are_refused_first(work, tmp_path, capsys):
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    _refused(capsys, ["solve", str(work / "b.yaml"), "--out", str(tmp_path / "loop")], "cannot be resolved")
    _refused(capsys, ["compare", str(work), str(work), "--out", str(tmp_path / "loop")], "cannot be resolved")
    # 245 bytes fit a folder name but not the temporary folder beside it: refused before the solve
    _refused(capsys, ["solve", str(work / "b.yaml"), "--out", str(tmp_path / ("a" * 245))], "at most 223")


def _write_many(folder: str, tag: int) -> None:
    for i in range(8):
        frame = pd.DataFrame({"i": [i], "tag": [tag]})
        write_results(Results("simulate", f"w{tag}", {"tag": tag, "i": i}, frame), Path(folder), {})


def test_concurrent_writes_end_in_one_whole_result(tmp_path):
    out = tmp_path / "out"
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_write_many, args=(str(out), tag)) for tag in (1, 2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    s = json.loads((out / "summary.json").read_text())
    assert s["i"] == 7 and s["tag"] in (1, 2)
    assert pd.read_csv(out / "timeseries.csv").tag.iloc[0] == s["tag"]  # one writer's folder, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_results_folder_follows_the_umask(work, tmp_path):
    code = ("import os, sys; os.umask(0o027); from hhv_nlp.cli import main; "
            f"sys.exit(main(['solve', {str(work / 'p.yaml')!r}, '--out', {str(tmp_path / 'out')!r}, '--quiet']))")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    assert (tmp_path / "out").stat().st_mode & 0o777 == 0o750
    assert (tmp_path / "out" / "summary.json").stat().st_mode & 0o777 == 0o640


def test_failed_run_removes_the_folders_it_created(work, tmp_path, capsys):
    (work / "fast.csv").write_text("time_s,speed_mps\n" + "".join(f"{t},{min(3.0 * t, 25.0)}\n" for t in range(20)))
    (work / "u.yaml").write_text(CONV.replace("c.csv", "fast.csv"))
    out = tmp_path / "a" / "b" / "out"
    assert main(["solve", str(work / "u.yaml"), "--out", str(out), "--quiet"]) == 1
    assert not (tmp_path / "a").exists()
    capsys.readouterr()
    shutil.rmtree(work)
