"""hhv-nlp compare: table and overlays for any results folders on the same cycle."""

import pandas as pd
import pytest

from hhv_nlp.cli import main


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    (d / "c.yaml").write_text("name: c\ntask: simulate\npowertrain: conventional\ncycle: wvu_city\n")
    (d / "h.yaml").write_text("name: h\ntask: simulate\npowertrain: hybrid\ncycle: wvu_city\n")
    assert main(["solve", str(d / "c.yaml"), "--out", str(d / "conv"), "--quiet"]) == 0
    assert main(["solve", str(d / "h.yaml"), "--out", str(d / "hyb"), "--quiet"]) == 0
    return d


def test_compare_identical_runs_agree_fully(two_runs, capsys):
    out = two_runs / "same"
    assert main(["compare", str(two_runs / "hyb"), str(two_runs / "hyb"), "--out", str(out)]) == 0
    t = pd.read_csv(out / "comparison.csv")
    assert (t.gear_agreement_percent == 100).all() and (t.rms_soc_difference == 0).all()
    assert t.fuel_kg.nunique() == 1
    mode_cols = [c for c in t.columns if c.startswith("share_")]
    assert ((t[mode_cols].sum(axis=1) - 100).abs() < 1e-3).all()  # modes partition the time (CSV: 6 digits)
    assert (out / "overlay_soc_pm_gear.png").exists() and (out / "overlay_engine_gears.png").exists()


def test_compare_hybrid_against_conventional(two_runs, capsys):
    assert main(["compare", str(two_runs / "conv"), str(two_runs / "hyb")]) == 0
    text = capsys.readouterr().out
    assert "conv" in text and "hyb" in text and "fuel_economy_mpg" in text


def test_compare_bad_inputs(two_runs, tmp_path, capsys):
    assert main(["compare", str(two_runs / "hyb")]) == 2
    assert main(["compare", str(two_runs / "hyb"), str(tmp_path)]) == 2
    assert "not a results folder" in capsys.readouterr().err
    (tmp_path / "n.yaml").write_text("name: n\ntask: simulate\npowertrain: conventional\ncycle: cbd_truck\n")
    assert main(["solve", str(tmp_path / "n.yaml"), "--out", str(tmp_path / "cbd"), "--quiet"]) == 0
    assert main(["compare", str(two_runs / "hyb"), str(tmp_path / "cbd")]) == 2
    assert "same cycle" in capsys.readouterr().err
