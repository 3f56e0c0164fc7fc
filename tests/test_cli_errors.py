"""Malformed problem files: one clear line on stderr, exit code 2, no traceback, nothing written or destroyed."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hhv_nlp.cli import main

GOOD = "name: p\ntask: simulate\npowertrain: conventional\n"

CASES = {
    "yaml_syntax": ("name: p\ntask: [simulate\n", ["not valid YAML", "line"]),
    "not_mapping": ("- a\n- b\n", ["expected a mapping"]),
    "missing_name": ("task: simulate\n", ["missing required key 'name'"]),
    "unknown_key": (GOOD + "tsk: x\n", ["unknown key 'tsk'", "did you mean 'task'"]),
    "bad_task": ("name: p\ntask: simulat\n", ["key 'task'", "did you mean 'simulate'"]),
    "design_out_of_range": (GOOD + "design:\n  engine_scale: 1.3\n", ["design.engine_scale", "[0.9, 1.1]"]),
    "design_not_number": (GOOD + "design:\n  engine_scale: big\n", ["design.engine_scale", "expected a number"]),
    "design_unknown": (GOOD + "design:\n  engine_size: 1.0\n",
                       ["design.engine_size", "did you mean 'design.engine_scale'"]),
    "hybrid_var_on_conventional": (GOOD + "design:\n  pm_displacement_l: 0.3\n", ["design.pm_displacement_l",
                                                                                  "conventional"]),
    "cycle_missing": (GOOD + "cycle: nowhere.csv\n", ["key 'cycle'", "not found"]),
    "cycle_bad_column": (GOOD + "cycle: bad.csv\n", ["key 'cycle'", "missing column 'speed_mps'"]),
    "vehicle_missing": (GOOD + "vehicle: truck.yaml\n", ["key 'vehicle'", "not found"]),
    "override_unknown": (GOOD + "vehicle_overrides:\n  vehicle.mass: 3\n", ["vehicle_overrides.vehicle.mass",
                                                                         "no such vehicle parameter"]),
    "override_range": (GOOD + "vehicle_overrides:\n  vehicle.accessory_power_w: -5\n",
                       ["vehicle.accessory_power_w", "[0, 50000]"]),
    "map_fit_unknown": (GOOD + "vehicle_overrides:\n  engine.map_fit: cvx\n",
                        ["engine.map_fit", "spline, convex", "did you mean 'convex'"]),
    "clutch_search_negative": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  clutch_search_passes: -1\n",
                               ["solver.clutch_search_passes"]),
    "window_search_polish_negative": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n"
                                      "  window_search_polish: -1\n", ["solver.window_search_polish"]),
    "method_unknown": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  method: radau\n",
                       ["solver.method", "collocation, envelope"]),
    "envelope_with_warm_start": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  method: envelope\n"
                                 "  warm_start: rules\n", ["solver.warm_start", "not used by solver.method envelope"]),
    "envelope_internal_setting": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  clutch_search_passes: 4\n",
                                  ["solver.clutch_search_passes", "not used by solver.method envelope",
                                   "internal", "expected only method, transcription"]),
    "envelope_torque_points_gone": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  method: envelope\n"
                                    "  envelope_torque_points: 2\n", ["unknown key 'solver.envelope_torque_points'"]),
    "rounding_gear_solve_not_bool": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n"
                                     "  rounding_gear_solve: maybe\n", ["solver.rounding_gear_solve"]),
    "clutch_search_moves_unknown": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n"
                                    "  clutch_search_moves: greedy\n", ["solver.clutch_search_moves", "trust, gain"]),
    "clutch_smoothing_increasing": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n"
                                    "  clutch_smoothing: [0.1, 0.3]\n",
                                    ["solver.clutch_smoothing", "strictly decreasing"]),
    "clutch_smoothing_zero": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  clutch_smoothing: [0.3, 0]\n",
                              ["solver.clutch_smoothing[1]"]),
    "warm_start_missing": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  method: collocation\n"
                           "  warm_start: nowhere\n",
                           ["solver.warm_start", "none, rules or a results folder", "timeseries.csv"]),
    "search_from_missing": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  method: collocation\n"
                            "  search_from: nowhere\n",
                            ["solver.search_from", "none or a results folder", "timeseries.csv"]),
    "search_max_iter_zero": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  clutch_search_max_iter: 0\n",
                             ["solver.clutch_search_max_iter", ">= 1"]),
    "window_length_one": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  window_search_length: 1\n",
                          ["solver.window_search_length", ">= 2"]),
    "window_margin_negative": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  window_search_margin: -1\n",
                               ["solver.window_search_margin", ">= 0"]),
    "relaxed_retry_unknown": ("name: p\ntask: benchmark\npowertrain: hybrid\nsolver:\n  relaxed_retry: dp\n",
                              ["solver.relaxed_retry", "rules, none"]),
    "number_as_text": (GOOD + "vehicle_overrides:\n  vehicle.accessory_power_w: 4e3\n", ["write 1.0e+6"]),
    "bad_fidelity": (GOOD + "model:\n  accumulator: polytropic\n", ["model.accumulator", "isothermal"]),
    "model_not_mapping": (GOOD + "model: thermal\n", ["key 'model'", "expected a mapping"]),
    "bad_powertrain": ("name: p\ntask: simulate\npowertrain: electric\n", ["key 'powertrain'"]),
    "window_decreasing": (GOOD + "cycle_window_s: [300, 100]\n", ["cycle_window_s", "strictly increasing"]),
    "window_outside": (GOOD + "cycle_window_s: [5000, 6000]\n", ["cycle_window_s", "at least two cycle nodes"]),
    "benchmark_conventional": ("name: p\ntask: benchmark\npowertrain: conventional\n",
                               ["key 'powertrain'", "hybrid"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_malformed_problem(case, tmp_path, capsys):
    text, fragments = CASES[case]
    (tmp_path / "bad.csv").write_text("time_s,speed\n0,0\n1,1\n")
    prob = tmp_path / "p.yaml"
    prob.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("earlier result")
    rc = main(["solve", str(prob), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert str(prob) in err
    for frag in fragments:
        assert frag in err, (frag, err)
    assert "Traceback" not in err
    assert (out / "summary.json").read_text() == "earlier result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "out", "p.yaml"]


def test_missing_problem_file(tmp_path, capsys):
    assert main(["solve", str(tmp_path / "none.yaml")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_validate_reports_each_file(tmp_path, capsys):
    good, bad = tmp_path / "g.yaml", tmp_path / "b.yaml"
    good.write_text(GOOD)
    bad.write_text(GOOD + "tsk: 1\n")
    assert main(["validate", str(good), str(bad)]) == 2
    cap = capsys.readouterr()
    assert "g.yaml: ok" in cap.out and "unknown key 'tsk'" in cap.err


def test_console_script_exit_code_and_no_traceback(tmp_path):
    prob = tmp_path / "p.yaml"
    prob.write_text("name: p\ntask: simulate\ndesign:\n  engine_scale: 2\n")
    r = subprocess.run([sys.executable, "-m", "hhv_nlp.cli", "solve", str(prob)], capture_output=True, text=True,
                       cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "design.engine_scale" in r.stderr
    assert not (tmp_path / "results").exists()


def test_cycle_window_poses_the_problem_on_part_of_the_cycle(tmp_path):
    from hhv_nlp.problem import load_problem

    f = tmp_path / "w.yaml"
    f.write_text(GOOD + "cycle_window_s: [100, 400]\n")
    p = load_problem(f)
    assert p.cycle.time_s[0] == 0.0 and p.cycle.time_s[-1] == 300.0
    f.write_text(GOOD)
    whole = load_problem(f).cycle
    assert np.array_equal(p.cycle.speed_mps, whole.speed_mps[(whole.time_s >= 100) & (whole.time_s <= 400)])


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parents[1] / "problems").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_shipped_problem_file_validates(path, capsys):
    """The problem files in problems/ are what users start from: each one reads and validates (folders they name,
    such as search_from's results folder, included)."""
    assert main(["validate", str(path)]) == 0
    assert ": ok (task " in capsys.readouterr().out
