"""The pipeline (task pipeline): every stage of the paper's Fig. 1 on a short cycle with a small design study,
its folders, the report's numbers against the stages' own results, and its refusals."""

import json
import re

import pytest

from hhv_nlp.cli import main
from hhv_nlp.control.improved_rules import read_rules

SMALL = """name: pipeline_small
task: pipeline
powertrain: hybrid
cycle: fmtv
cycle_window_s: [0, 90]
model:
  accumulator: adiabatic
soc:
  initial: 0.5
solver:
  design_study:
    hypercube_points: 2
    starts: 1
    sqp_max_iter: 1
    design_space: {engine_scale: [0.97, 0.97], pm_gear_ratio: [2.12, 2.12], acc_gas_volume_min_l: [105.1, 105.1],
                   acc_gas_mass_kg: [24.7, 24.7], acc_fluid_volume_l: [111.9, 111.9]}
  dp: {soc_points: 51, stroke_points: 11}
  calibrate_rules: false
  workers: 1
"""


@pytest.fixture(scope="module")
def pipeline_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("pipeline")
    (d / "p.yaml").write_text(SMALL)
    assert main(["solve", str(d / "p.yaml"), "--out", str(d / "res"), "--quiet"]) == 0
    return d / "res"


def _summary(folder, stage=None):
    return json.loads(((folder / stage) if stage else folder).joinpath("summary.json").read_text())


@pytest.mark.slow
def test_every_stage_is_written_and_the_report_quotes_them(pipeline_run):
    top = _summary(pipeline_run)
    for stage in ("conventional", "stage1", "dp", "nlp", "stage1_improved_rules", "stage2"):
        s = _summary(pipeline_run, stage)
        assert s["pipeline_stage"] == stage
        assert top["stages"][stage]["fuel_economy_mpg"] == pytest.approx(s["fuel_economy_mpg"], rel=1e-12)
        assert stage in top["stage_seconds"]
        for f in s["figures"]:
            assert (pipeline_run / stage / f).is_file()
    report = (pipeline_run / "reproduction.md").read_text()
    s1, s2, dp = (_summary(pipeline_run, k) for k in ("stage1", "stage2", "dp"))
    conv = _summary(pipeline_run, "conventional")["fuel_economy_mpg"]
    assert f"| conventional (§5) | 6.27 | {conv:.2f} |" in report
    assert re.search(rf"\| stage 1, baseline rules \(Table 3\) \| 7.6 \(\+21.2 %\) \| {s1['fuel_economy_mpg']:.2f} ",
                     report)
    assert f"| DP at the stage-1 design (§8) | 9.06 (+44.5 %) | {dp['fuel_economy_mpg']:.2f}" in report
    assert f"{s2['fuel_economy_mpg']:.2f}" in report
    for f in top["figures"]:
        assert (pipeline_run / f).is_file()


@pytest.mark.slow
def test_the_stages_are_the_papers_sequence(pipeline_run):
    s1, s2 = _summary(pipeline_run, "stage1"), _summary(pipeline_run, "stage2")
    dp, nlp = _summary(pipeline_run, "dp"), _summary(pipeline_run, "nlp")
    assert s1["controller"] == "baseline_rules" and s1["p_max_bar"] == 420
    assert s2["controller"] == "improved_rules" and s2["p_max_bar"] == 350
    # the DP and the NLP solve the same problem at the stage-1 design
    assert dp["design"] == pytest.approx(s1["design"], rel=1e-12)
    assert nlp["design"] == pytest.approx(s1["design"], rel=1e-12)
    assert nlp["fuel_kg"] == pytest.approx(dp["fuel_kg"], rel=0.02)
    rules = read_rules(pipeline_run / "rules" / "rules.yaml", 7, "test")
    assert rules.source["design"] == pytest.approx(s1["design"], rel=1e-12)
    assert _summary(pipeline_run, "stage1_improved_rules")["controller"] == "improved_rules"


def test_pipeline_refuses_another_controller_and_bad_stage_options(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(SMALL.replace("powertrain: hybrid\n", "powertrain: hybrid\ncontroller: stock\n"))
    assert main(["validate", str(p)]) == 2
    assert "the pipeline's stage 1 drives with baseline_rules" in capsys.readouterr().err
    p.write_text(SMALL.replace("starts: 1", "starts: -1"))
    assert main(["validate", str(p)]) == 2
    assert "key 'solver.design_study.starts'" in capsys.readouterr().err
    p.write_text(SMALL.replace("dp: {soc_points: 51", "dp: {soc_point: 51"))
    assert main(["validate", str(p)]) == 2
    assert "unknown key 'solver.dp.soc_point'" in capsys.readouterr().err


def test_a_failed_nlp_stage_is_reported_and_the_pipeline_goes_on(tmp_path, monkeypatch):
    from hhv_nlp.ocp.ipopt import SolverFailure
    from hhv_nlp.tasks import benchmark

    def failing(problem, quiet=True):
        raise SolverFailure("benchmark NLP (envelope, integer)", "Infeasible_Problem_Detected", 94)

    monkeypatch.setattr(benchmark, "run", failing)
    text = SMALL.replace("[0, 90]", "[0, 40]").replace("starts: 1", "starts: 0")
    (tmp_path / "p.yaml").write_text(text)
    assert main(["solve", str(tmp_path / "p.yaml"), "--out", str(tmp_path / "res"), "--quiet"]) == 0
    top = _summary(tmp_path / "res")
    assert top["failed_stages"]["nlp"]["status"] == "Infeasible_Problem_Detected"
    assert "nlp" not in top["stages"] and not (tmp_path / "res" / "nlp").exists()
    assert "failed, IPOPT status Infeasible_Problem_Detected" in (tmp_path / "res" / "reproduction.md").read_text()
    assert (tmp_path / "res" / "stage2" / "summary.json").is_file()
