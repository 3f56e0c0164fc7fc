"""The design study's executors (hhv_nlp/sequential/parallel.py): a Dask cluster gives the process pool's results,
the errors of a scheduler that cannot be used, and the command line's --workers and --scheduler."""

import socket
import sys

import numpy as np
import pytest

from hhv_nlp.cli import main
from hhv_nlp.schema import ProblemError
from hhv_nlp.sequential.parallel import check_worker_versions, open_executor

STUDY = """name: s
task: sequential_design
powertrain: hybrid
controller: baseline_rules
cycle_window_s: [0, 60]
model: {accumulator: adiabatic}
soc: {initial: 0.5}
solver:
  design_space: {engine_scale: [1.0, 1.0]}
  hypercube_points: 3
  starts: 0
"""
SIMULATE = "name: p\ntask: simulate\npowertrain: conventional\n"


@pytest.fixture(scope="module")
def small_study(fmtv_vehicle):
    """An evaluator on a 100 s window with the Table 2 figures fixed by a flat table (no NLPs: the executors are
    under test, not the performance tasks), and four designs: three of a hypercube and one whose precharge is above
    p_max (an evaluation without a simulation, its fuel economy NaN)."""
    from hhv_nlp.cycles import load_cycle
    from hhv_nlp.sequential.evaluation import DesignEvaluator, DesignSpace, PerformanceTable, Table2
    from hhv_nlp.sequential.hypercube import maximin_hypercube

    table = PerformanceTable((0.9, 1.1), (23.5, 23.5), ((57.0, 50.0), (57.0, 50.0)))
    ev = DesignEvaluator(fmtv_vehicle, load_cycle("fmtv").window(0.0, 100.0), "adiabatic", 0.5, "baseline_rules",
                         Table2(), table)
    space = DesignSpace()
    unit, _ = maximin_hypercube(3, 6, 5, seed=2)
    dense = dict(fmtv_vehicle["design"], engine_scale=1.0, acc_gas_volume_min_l=62.0, acc_fluid_volume_l=10.0,
                 acc_gas_mass_kg=31.5)
    return ev, [space.design(u) for u in unit] + [dense]


def _exact(evaluations):
    """The evaluations without their times, as text: equal text is equal numbers to the last bit (NaN included)."""
    return [repr({k: v for k, v in e.items() if k != "seconds"}) for e in evaluations]


def test_dask_local_cluster_gives_the_process_pools_results(small_study, capsys):
    pytest.importorskip("dask.distributed")
    from concurrent.futures import ProcessPoolExecutor

    from dask.distributed import LocalCluster

    from hhv_nlp.sequential.multistart import evaluate_points

    ev, designs = small_study
    with ProcessPoolExecutor(2) as pool:
        by_pool = evaluate_points(ev, designs, pool)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with open_executor(1, cluster) as (ex, where):
            assert where.startswith("the Dask cluster at tcp://") and "(2 workers connected)" in where
            by_dask = evaluate_points(ev, designs, ex, quiet=False)
    assert _exact(by_dask) == _exact(by_pool)
    assert _exact(by_pool) == _exact(evaluate_points(ev, designs, None))  # and both the calling process's
    assert [e["design"] for e in by_dask] == designs  # in the designs' order, whatever the order they finished in
    assert np.isnan(by_dask[-1]["charge_neutral_mpg"]) and not by_dask[-1]["feasible"]
    assert any(e["feasible"] for e in by_dask)
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split(":")[0] for ln in lines if ln.startswith("  design")] == [f"  design {n}/4" for n in range(1, 5)]


def test_a_callers_client_is_used_and_left_open():
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    from hhv_nlp.sequential.parallel import run_all

    done = []
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster, set_as_default=False) as client:
        with open_executor(4, client) as (ex, where):
            assert where == f"the Dask cluster at {cluster.scheduler_address} (1 worker connected)"
            assert run_all(pow, [(2, k) for k in range(5)], ex, lambda n, total, r: done.append(n)) == [
                1, 2, 4, 8, 16]
        assert client.status == "running"  # its owner closes it
    assert done == [1, 2, 3, 4, 5]


def test_a_scheduler_without_dask_names_the_flag_and_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if the extra were not installed
    with pytest.raises(ProblemError, match=r"--scheduler: .*dask.distributed.*not installed") as err:
        with open_executor(2, "tcp://127.0.0.1:8786"):
            pass
    assert 'pip install "hhv_nlp[cluster]"' in str(err.value)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_or_malformed_scheduler_address_is_named():
    pytest.importorskip("dask.distributed")
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    with pytest.raises(ProblemError, match=rf"--scheduler: no Dask scheduler reached at '{address}' within 1s"):
        with open_executor(2, address, timeout="1s"):
            pass
    with pytest.raises(ProblemError, match=r"--scheduler: '127.0.0.1' is not a scheduler address .*tcp://HOST:8786"):
        with open_executor(2, "127.0.0.1", timeout="1s"):
            pass


def test_every_worker_needs_this_version_of_hhv_nlp():
    from hhv_nlp import __version__

    check_worker_versions({"tcp://a:1": __version__, "tcp://b:1": __version__}, "tcp://s:8786")
    with pytest.raises(ProblemError, match=r"worker tcp://b:1 of the Dask cluster at tcp://s:8786 runs hhv_nlp 0\.0"):
        check_worker_versions({"tcp://a:1": __version__, "tcp://b:1": "0.0.1"}, "tcp://s:8786")
    with pytest.raises(ProblemError, match=r"worker tcp://a:1 .* cannot import hhv_nlp \(ModuleNotFoundError"):
        check_worker_versions({"tcp://a:1": ModuleNotFoundError("No module named 'hhv_nlp'")}, "tcp://s:8786")


def _solve_refused(tmp_path, capsys, text: str, *flags: str) -> str:
    """``hhv-nlp solve`` with ``flags`` on the problem ``text``: exit 2, one line on stderr (returned), nothing
    written, the earlier result left as it was."""
    prob = tmp_path / "p.yaml"
    prob.write_text(text)
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    (out / "summary.json").write_text("earlier result")
    assert main(["solve", str(prob), "--out", str(out / "new"), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "p.yaml"]
    assert [p.name for p in out.iterdir()] == ["summary.json"]
    assert (out / "summary.json").read_text() == "earlier result"
    return err


@pytest.mark.parametrize("value", ["0", "-1", "two", "1.5", "257", ""])
def test_a_bad_workers_flag_is_refused(value, tmp_path, capsys):
    err = _solve_refused(tmp_path, capsys, STUDY, f"--workers={value}")
    assert f"--workers: expected a whole number of processes from 1 to 256, got {value!r}" in err


def test_parallel_flags_on_a_task_without_parallel_evaluations_are_refused(tmp_path, capsys):
    err = _solve_refused(tmp_path, capsys, SIMULATE, "--scheduler", "tcp://127.0.0.1:8786")
    assert "--scheduler: task simulate has no parallel evaluations" in err and "sequential_design" in err
    err = _solve_refused(tmp_path, capsys, SIMULATE, "--workers", "2")
    assert "--workers: task simulate has no parallel evaluations" in err


def test_workers_and_scheduler_together_or_an_empty_scheduler_are_refused(tmp_path, capsys):
    err = _solve_refused(tmp_path, capsys, STUDY, "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786")
    assert "--workers and --scheduler: give one" in err
    err = _solve_refused(tmp_path, capsys, STUDY, "--scheduler", " ")
    assert "--scheduler: expected the address of a Dask scheduler" in err


def test_the_design_study_with_a_scheduler_and_no_dask_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    err = _solve_refused(tmp_path, capsys, STUDY, "--scheduler", "tcp://127.0.0.1:8786")
    assert 'pip install "hhv_nlp[cluster]"' in err


def test_the_workers_flag_overrides_the_problems(tmp_path):
    from hhv_nlp.cli import _parallel_flags
    from hhv_nlp.problem import load_problem

    prob = tmp_path / "p.yaml"
    prob.write_text(STUDY + "  workers: 3\n")
    problem = load_problem(prob)
    assert problem.solver["workers"] == 3 and "scheduler" not in problem.solver
    _parallel_flags(problem, 1, None)
    assert problem.solver["workers"] == 1 and "scheduler" not in problem.solver
    _parallel_flags(problem, None, "tcp://h:8786")
    assert problem.solver["scheduler"] == "tcp://h:8786"
