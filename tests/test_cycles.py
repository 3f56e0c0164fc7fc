"""Duty-cycle statistics (paper §5) and the cycle loader."""

import numpy as np
import pytest

from hhv_nlp.cycles import BUILTIN_CYCLES, CycleError, load_cycle


def test_fmtv_duty_cycle_statistics(fmtv_cycle):
    st = fmtv_cycle.statistics()
    assert st["duration_s"] == pytest.approx(2140, rel=0.03)
    assert st["distance_km"] == pytest.approx(26.6, rel=0.03)
    shares = st["segment_shares"]
    assert shares["secondary"] == pytest.approx(0.5, abs=0.03)
    assert shares["primary"] == pytest.approx(0.2, abs=0.03)
    assert shares["cross_country"] == pytest.approx(0.3, abs=0.03)
    # secondary: stop-and-go with lower peaks than the primary segment
    seg = fmtv_cycle.segment
    v = fmtv_cycle.speed_mps
    assert v[seg == "secondary"].max() < v[seg == "primary"].max()
    assert st["stops"] >= 8
    # cross country at a constant 35 mph once up to speed
    cc = v[seg == "cross_country"]
    assert np.median(cc) == pytest.approx(35 * 0.44704, abs=0.01)
    # truck-realistic accelerations
    assert st["max_accel_mps2"] <= 0.8 + 1e-9


def test_fmtv_terrain_statistics(fmtv_cycle):
    c = fmtv_cycle
    elev = np.concatenate([[0.0], np.cumsum(np.tan(c.grade_mean) * c.v_mean * c.dt)])
    cc = np.concatenate([c.segment_interval == "cross_country", [True]])
    e = elev[cc]
    assert e.max() == pytest.approx(26.5, abs=1.0)
    assert e.max() - e.min() == pytest.approx(40.0, abs=1.5)
    assert np.all(c.grade_rad[c.segment != "cross_country"] == 0.0)


@pytest.mark.parametrize("name,duration,km", [("udds", 1369, 11.990), ("hwfet", 765, 16.507)])
def test_federal_cycles_match_published_figures(name, duration, km):
    c = load_cycle(name)
    assert c.duration_s == pytest.approx(duration, abs=1)
    assert c.distance_m / 1e3 == pytest.approx(km, rel=0.002)


def test_all_builtin_cycles_load():
    for name in BUILTIN_CYCLES:
        c = load_cycle(name)
        assert c.n_intervals > 100 and c.distance_m > 0


def test_csv_with_grade_percent_and_relative_path(tmp_path):
    (tmp_path / "c.csv").write_text("time_s,speed_mps,grade_percent\n0,0,0\n1,1,2\n2,2,2\n3,0,0\n")
    c = load_cycle("c.csv", tmp_path)
    assert c.grade_rad[1] == pytest.approx(np.arctan(0.02))
    assert c.distance_m == pytest.approx(0.5 + 1.5 + 1.0)


@pytest.mark.parametrize("text,msg", [
    ("time_s,speed\n0,0\n1,1\n", "missing column 'speed_mps'"),
    ("time_s,speed_mps\n0,0\n0,1\n", "strictly increasing"),
    ("time_s,speed_mps\n0,0\n1,-1\n", ">= 0"),
    ("time_s,speed_mps\n0,0\n", "at least two rows"),
    ("time_s,speed_mps\n0,a\n1,1\n", "numbers"),
])
def test_bad_cycle_files(tmp_path, text, msg):
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(CycleError, match=msg):
        load_cycle(str(tmp_path / "bad.csv"))


def test_two_launches_cycle_is_what_it_says():
    """The synthetic test cycle: 77 one-second intervals, two launches at 0.8 m/s^2 to 12 m/s, braking at 1 m/s^2,
    a distance that follows from the trapezoids (2 x (90 + 96 + 72) m)."""
    from hhv_nlp.cycles import two_launches_cycle

    c = two_launches_cycle()
    assert c.n_intervals == 77 and c.speed_mps.max() == 12.0
    assert np.isclose(c.accel.max(), 0.8) and np.isclose(c.accel.min(), -1.0)
    assert np.isclose(np.sum(c.v_mean * c.dt), 2 * (90.0 + 96.0 + 72.0))


def test_a_run_of_intervals_keeps_each_interval_as_it_was(fmtv_cycle):
    """Cycle.intervals(a0, a1) is intervals a0 .. a1 - 1 with their own durations, speeds, accelerations, grades
    and segments (time restarting at 0); an empty or out-of-range run is refused."""
    sub = fmtv_cycle.intervals(100, 130)
    assert sub.n_intervals == 30 and sub.time_s[0] == 0.0
    for name in ("dt", "v_mean", "accel", "grade_mean", "segment_interval"):
        assert np.array_equal(getattr(sub, name), getattr(fmtv_cycle, name)[100:130]), name
    assert sub.duration_s == pytest.approx(fmtv_cycle.time_s[130] - fmtv_cycle.time_s[100])
    last = fmtv_cycle.intervals(fmtv_cycle.n_intervals - 1, fmtv_cycle.n_intervals)
    assert last.speed_mps[-1] == fmtv_cycle.speed_mps[-1]
    for a0, a1 in ((5, 5), (-1, 3), (0, fmtv_cycle.n_intervals + 1)):
        with pytest.raises(ValueError, match="expected intervals"):
            fmtv_cycle.intervals(a0, a1)
