"""Hostile and impossible input: one short line, exit 2 (bad input) or 1 (a well-formed problem the truck cannot
do, with its status), never a traceback, nothing written, never a number reported as if the run had worked."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from hhv_nlp.cli import main
from hhv_nlp.data import data_path
from hhv_nlp.results import json_text

CONV = "name: p\ntask: simulate\npowertrain: conventional\n"
HYB = "name: p\ntask: simulate\npowertrain: hybrid\n"


def _solve(tmp_path: Path, text: str, capsys, *extra: str) -> tuple[int, str]:
    f = tmp_path / "p.yaml"
    f.write_text(text)
    rc = main(["solve", str(f), "--out", str(tmp_path / "out"), "--quiet", *extra])
    return rc, capsys.readouterr().err


def _one_line(err: str, limit: int = 400) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err[:2000]
    assert "Traceback" not in err and len(lines[0]) < limit, lines[0][:2000]
    return lines[0]


def _csv(path: Path, t, v) -> Path:
    lines = ["time_s,speed_mps"] + [f"{float(a)!r},{float(b)!r}" for a, b in zip(t, v, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


# ---------------------------------------------------------------------------------------------- YAML limits
# the anchors under a free-form mapping and the last one used as the name: reading the name expands them all
LAUGHS = "solver:\n  a: &a [lol,lol,lol,lol,lol,lol,lol,lol,lol]\n" + "".join(
    f"  {c}: &{c} [{','.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True)) + (
    "name: *i\ntask: simulate\n")


def test_billion_laughs_is_refused_quickly(tmp_path, capsys):
    assert len(LAUGHS.encode()) < 500  # the classic few hundred bytes, 9**9 values when expanded
    f = tmp_path / "laughs.yaml"
    f.write_text(LAUGHS)
    t0 = time.perf_counter()
    assert main(["validate", str(f)]) == 2
    assert time.perf_counter() - t0 < 5.0
    assert "expand to more than" in _one_line(capsys.readouterr().err)


def test_an_expanding_value_in_a_message_is_quoted_short(tmp_path, capsys):
    # four levels (6561 strings, 46 kB as text) pass the expansion bound; the message quoting it must stay short
    text = "a: &a [lol,lol,lol,lol,lol,lol,lol,lol,lol]\n" + "".join(
        f"{c}: &{c} [{','.join([f'*{p}'] * 9)}]\n" for p, c in zip("abc", "bcd", strict=True))
    text = "solver:\n  " + text.replace("\n", "\n  ").rstrip() + "\nname: *d\ntask: simulate\n"
    rc, err = _solve(tmp_path, text, capsys)
    assert rc == 2
    line = _one_line(err)
    assert "key 'name'" in line and "..." in line


def test_deep_nesting_is_refused(tmp_path, capsys):
    rc, err = _solve(tmp_path, "name: " + "[" * 5000 + "]" * 5000 + "\n", capsys)
    assert rc == 2 and "nesting deeper than" in _one_line(err)


def test_duplicate_keys_are_refused(tmp_path, capsys):
    rc, err = _solve(tmp_path, CONV + "name: q\n", capsys)
    assert rc == 2
    line = _one_line(err)
    assert "'name' appears twice" in line and "lines 1 and 4" in line


def test_many_aliases_are_refused(tmp_path, capsys):
    rc, err = _solve(tmp_path, CONV + "description: &d x\nx: [" + ", ".join(["*d"] * 200) + "]\n", capsys)
    assert rc == 2 and "aliases" in _one_line(err)


# ------------------------------------------------------------------------------------- vehicle files, cycles
def test_empty_vehicle_file_with_an_override(tmp_path, capsys):
    (tmp_path / "v.yaml").write_text("")
    rc, err = _solve(tmp_path, CONV + "vehicle: v.yaml\nvehicle_overrides:\n  engine.idle_speed_rpm: 700\n", capsys)
    assert rc == 2 and "missing required key" in _one_line(err)


def test_scalar_group_with_an_override(tmp_path, capsys):
    text = data_path("vehicles", "fmtv.yaml").read_text()
    lines = text.splitlines()
    start = lines.index("engine:")
    end = next(i for i in range(start + 1, len(lines)) if lines[i] and not lines[i].startswith((" ", "#")))
    (tmp_path / "v.yaml").write_text("\n".join(lines[:start] + ["engine: 5"] + lines[end:]) + "\n")
    rc, err = _solve(tmp_path, CONV + "vehicle: v.yaml\nvehicle_overrides:\n  engine.idle_speed_rpm: 700\n", capsys)
    assert rc == 2
    line = _one_line(err)
    assert "key 'engine'" in line and "expected a mapping" in line


@pytest.mark.parametrize("case, t, v, words", [
    ("all_zero", np.arange(20.0), np.zeros(20), "never moves"),
    ("huge_speed", np.arange(5.0), [0, 1e308, 1e308, 3, 0], "at most 60 m/s"),
    ("huge_times", [0, 1e299, 1e300], [0, 5, 0], "at most 1e+06 s"),
    ("tiny_step", [0, 1e-9, 1], [0, 5, 0], "at least 0.001 s"),
])
def test_impossible_cycles(tmp_path, capsys, case, t, v, words):
    _csv(tmp_path / "c.csv", t, v)
    rc, err = _solve(tmp_path, CONV + "cycle: c.csv\n", capsys)
    assert rc == 2
    line = _one_line(err)
    assert "key 'cycle'" in line and words in line
    assert not (tmp_path / "out").exists()


def test_a_1_khz_cycle_is_accepted(tmp_path, capsys):
    t = np.round(np.arange(0, 20.0005, 0.001), 3)  # as written with %.3f: some steps a hair under 1 ms
    v = np.minimum(t, 20 - t) * 0.5
    (tmp_path / "khz.csv").write_text("time_s,speed_mps\n" + "".join(f"{a:.3f},{b:.4f}\n" for a, b in zip(t, v,
                                                                                                        strict=True)))
    assert main(["cycle", str(tmp_path / "khz.csv")]) == 0
    assert "20 s" in capsys.readouterr().out


def test_cycle_window_that_never_moves(tmp_path, capsys):
    _csv(tmp_path / "c.csv", np.arange(40.0), np.r_[np.zeros(20), np.linspace(0, 5, 20)])
    rc, err = _solve(tmp_path, CONV + "cycle: c.csv\ncycle_window_s: [0, 15]\n", capsys)
    assert rc == 2 and "never moves" in _one_line(err)


def test_cycle_command_checks_the_plot_path_first(tmp_path, capsys):
    assert main(["cycle", "fmtv", "--plot", str(tmp_path / "nodir" / "x.png")]) == 2
    assert "does not exist" in _one_line(capsys.readouterr().err)
    assert main(["cycle", "fmtv", "--plot", str(tmp_path)]) == 2
    assert "expected a PNG file name" in _one_line(capsys.readouterr().err)


def test_malformed_csv_gives_one_line(tmp_path, capsys):
    (tmp_path / "c.csv").write_text("time_s,speed_mps\n0,1\n1,2,3,4\n2,0\n")
    rc, err = _solve(tmp_path, CONV + "cycle: c.csv\n", capsys)
    assert rc == 2 and "cannot be read as CSV" in _one_line(err)


# ------------------------------------------------------------------------------------ silent wrong answers
@pytest.mark.parametrize("task", ["simulate", "dp"])
def test_pressure_limit_below_precharge(tmp_path, capsys, task):
    text = f"name: p\ntask: {task}\npowertrain: hybrid\nvehicle_overrides:\n  accumulator.max_pressure_bar: 50\n"
    rc, err = _solve(tmp_path, text, capsys)
    assert rc == 2
    line = _one_line(err)
    assert "accumulator.max_pressure_bar" in line and "precharge pressure" in line
    assert not (tmp_path / "out").exists()


def _unfollowable(tmp_path: Path) -> Path:
    # 0 -> 25 m/s in 8 s is 3 m/s^2: beyond a 15 t truck
    t = np.arange(30.0)
    v = np.r_[np.linspace(0, 25, 9), np.full(12, 25.0), np.linspace(25, 0, 9)]
    return _csv(tmp_path / "fast.csv", t, v)


@pytest.mark.parametrize("powertrain", ["conventional", "hybrid"])
def test_simulation_that_misses_the_trace_fails(tmp_path, capsys, powertrain):
    _unfollowable(tmp_path)
    text = f"name: p\ntask: simulate\npowertrain: {powertrain}\ncycle: fast.csv\n"
    rc, err = _solve(tmp_path, text, capsys)
    assert rc == 1
    line = _one_line(err, 600)
    assert "trace_not_followed" in line and "intervals" in line and "N m" in line
    assert not (tmp_path / "out").exists()


def test_simulation_that_misses_the_trace_reports_when_asked(tmp_path, capsys):
    _unfollowable(tmp_path)
    text = CONV + "cycle: fast.csv\nsolver:\n  allow_trace_miss: true\n"
    rc, _ = _solve(tmp_path, text, capsys)
    assert rc == 0

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    s = json.loads((tmp_path / "out" / "summary.json").read_text(), parse_constant=refuse)  # strict JSON
    assert s["trace_miss_intervals"] > 0


def test_json_has_no_infinity():
    text = json_text({"a": float("inf"), "b": [1.0, float("nan")], "c": np.float64("-inf"), "d": 2.5})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": None, "d": 2.5}


def test_steep_grade_answers_agree(tmp_path, capsys):
    text = "name: g\ntask: gradeability\nsolver:\n  grades_percent: [40.0]\n  min_speeds_mph: [5.0]\n"
    rc, _ = _solve(tmp_path, text, capsys)
    assert rc == 0
    g = json.loads((tmp_path / "out" / "summary.json").read_text())["grades"][0]
    assert g["nlp_gear"] is not None and g["nlp_speed_mph"] > 1.0
    assert g["nlp_speed_mph"] == pytest.approx(g["rootfind_speed_mph"], abs=0.01)


def test_grade_the_truck_cannot_climb(tmp_path, capsys):
    text = ("name: g\ntask: gradeability\ndesign:\n  engine_scale: 0.9\nvehicle_overrides:\n"
            "  vehicle.sprung_mass_kg: 80000\nsolver:\n  grades_percent: [40.0]\n  min_speeds_mph: [5.0]\n")
    rc, err = _solve(tmp_path, text, capsys)
    assert rc == 1 and "grade_not_climbable" in _one_line(err)
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------------ messages
def test_folder_as_problem_file(tmp_path, capsys):
    assert main(["solve", str(tmp_path), "--quiet"]) == 2
    assert "is a folder, expected a YAML file" in _one_line(capsys.readouterr().err)


def test_solver_key_on_simulate_names_the_allowed_keys(tmp_path, capsys):
    rc, err = _solve(tmp_path, CONV + "solver:\n  max_iter: 5\n", capsys)
    assert rc == 2
    line = _one_line(err)
    assert "solver.max_iter" in line and "allowed keys: allow_trace_miss" in line


def test_range_without_a_dash_unit(tmp_path, capsys):
    rc, err = _solve(tmp_path, HYB + "design:\n  engine_scale: 2\n", capsys)
    assert rc == 2
    line = _one_line(err)
    assert "a number in [0.9, 1.1], got 2" in line and " -" not in line.split("got")[0]


def test_long_values_are_quoted_short(tmp_path, capsys):
    text = "name: p\npowertrain: conventional\ndescription: " + "x" * 5000 + "\ntask: [" + "y" * 5000 + "]\n"
    rc, err = _solve(tmp_path, text, capsys)
    assert rc == 2
    assert len(_one_line(err)) < 300
