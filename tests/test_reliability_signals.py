"""Ctrl-C and SIGTERM stop a run anywhere (start-up, IPOPT, DP) with one line and exit 130 / 143; nothing is
written and an earlier result is left as it was. Each run is a real process, signalled once it shows progress."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hhv_nlp.cli import main

pytestmark = pytest.mark.slow


def _default_signals() -> None:
    # a run started from a background job inherits SIGINT ignored, and a run keeps an ignored signal ignored
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _start(args: list[str]) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")  # progress lines reach the pipe as they are printed
    return subprocess.Popen([sys.executable, "-m", "hhv_nlp.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, preexec_fn=_default_signals)


def _signal_when(proc: subprocess.Popen, marker: str, sig: int, timeout: float = 240.0) -> list[str]:
    """Read the run's output until a line holds ``marker``, then send ``sig``; returns the lines read."""
    seen: list[str] = []
    t0 = time.monotonic()
    for line in proc.stdout:
        seen.append(line)
        if marker in line:
            proc.send_signal(sig)
            return seen
        if time.monotonic() - t0 > timeout:
            break
    proc.kill()
    raise AssertionError(f"no line with {marker!r} in the run's output: {''.join(seen)[-2000:]}")


@pytest.fixture
def earlier(tmp_path: Path, capsys) -> Path:
    """An earlier result in the folder every run below is asked to replace."""
    (tmp_path / "p.yaml").write_text("name: p\ntask: simulate\npowertrain: conventional\n")
    out = tmp_path / "out"
    assert main(["solve", str(tmp_path / "p.yaml"), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    return out


def _check_stopped(proc: subprocess.Popen, code: int, out: Path, before: bytes) -> None:
    rest, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err[-2000:]
    assert "Traceback" not in err
    name = "SIGINT" if code == 130 else "SIGTERM"
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"interrupted by {name}: stopped, nothing written"), err[-2000:]
    assert (out / "summary.json").read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith(".")) == []  # no temp, no lock
    assert "results written" not in rest


def test_sigint_inside_ipopt_stops_the_benchmark(tmp_path, earlier):
    (tmp_path / "b.yaml").write_text("name: b\ntask: benchmark\npowertrain: hybrid\ncycle_window_s: [0, 300]\n"
                                     "soc:\n  initial: 0.5\n")
    before = (earlier / "summary.json").read_bytes()
    proc = _start(["solve", str(tmp_path / "b.yaml"), "--out", str(earlier)])
    lines = _signal_when(proc, "iter    objective", signal.SIGINT)  # IPOPT's first iteration header
    assert any("benchmark NLP" in ln for ln in lines)
    _check_stopped(proc, 130, earlier, before)


def test_sigterm_during_dp_stops_it_and_a_second_run_is_refused(tmp_path, earlier, capsys):
    (tmp_path / "d.yaml").write_text("name: d\ntask: dp\npowertrain: hybrid\nmodel:\n  accumulator: adiabatic\n"
                                     "soc:\n  initial: 0.5\n")
    before = (earlier / "summary.json").read_bytes()
    proc = _start(["solve", str(tmp_path / "d.yaml"), "--out", str(earlier)])
    seen = []
    for line in proc.stdout:  # wait until the run holds the folder's lock
        seen.append(line)
        if "dp backward" in line:
            break
    assert main(["solve", str(tmp_path / "p.yaml"), "--out", str(earlier), "--quiet"]) == 2
    assert "being written by another hhv-nlp run" in capsys.readouterr().err
    proc.send_signal(signal.SIGTERM)
    _check_stopped(proc, 143, earlier, before)
    assert json.loads(before)["problem"] == "p"


@pytest.mark.parametrize("delay_s", [0.8, 1.5])  # while the numerical packages load (a run takes seconds)
def test_sigint_at_start_up(tmp_path, earlier, delay_s):
    before = (earlier / "summary.json").read_bytes()
    proc = _start(["solve", str(tmp_path / "p.yaml"), "--out", str(earlier)])
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    rest, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err, err[-2000:]
    assert (earlier / "summary.json").read_bytes() == before


def test_a_signal_that_a_library_turns_into_its_own_error_still_stops_the_run(monkeypatch, capsys):
    """A SIGINT landing inside a C extension's call can surface as that library's ``SystemError`` (seen from
    CasADi's ``__array__``); the run must still end as interrupted: exit 130, one line, no traceback."""
    import hhv_nlp.cli as cli

    def run_in_library(argv):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the handler raises here
        except BaseException as exc:
            raise SystemError("<method 'get' of 'dict' objects> returned a result with an exception set") from exc
        raise AssertionError("the signal was not delivered")

    monkeypatch.setattr(cli, "_run", run_in_library)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal, also in a background job
    try:
        assert cli.main(["validate", "x.yaml"]) == 130
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("interrupted by SIGINT: stopped, nothing written")


def test_an_error_without_a_signal_is_not_taken_for_an_interrupt(monkeypatch):
    import hhv_nlp.cli as cli

    def failing(argv):
        raise SystemError("a library's own failure")

    monkeypatch.setattr(cli, "_run", failing)
    with pytest.raises(SystemError):
        cli.main(["validate", "x.yaml"])
