"""Interval models compiled to machine code: the same values and derivatives as CasADi's virtual machine, the
cache reused, and the interpreted fallback where no compiler is found."""

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from hhv_nlp.cycles import two_launches_cycle
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.compiled import MIN_INTERVALS, compiled_derivatives, compiler
from hhv_nlp.ocp.envelope import EnvelopeNLP
from hhv_nlp.ocp.pm_options import benchmark_options
from hhv_nlp.ocp.separable import interval_derivatives


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HHV_NLP_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture
def no_compiler(tmp_path, monkeypatch):
    empty = tmp_path / "empty_bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("CC", raising=False)


def _model():
    s0, s1, z, q = ca.SX.sym("s0", 1), ca.SX.sym("s1", 1), ca.SX.sym("z", 2), ca.SX.sym("q", 2)
    f = q[0] * ca.exp(z[0]) + z[1] ** 2
    c = ca.vertcat(s1 - s0 - q[1] * ca.sin(z[0]) * z[1], z[0] * z[1] - s0 ** 3)
    return interval_derivatives(ca.Function("m", [s0, s1, z, q], [f, c]), 1, 2, 2)


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler (the fallback is tested below)")
def test_compiled_model_is_the_interpreted_one_and_is_cached(cache):
    d = _model()
    (c,), report = compiled_derivatives([d])
    assert report.compiled == 1 and report.cached == 0 and report.interpreted == 0
    assert isinstance(c.hessian, ca.Function) and c.hessian.class_name() == "External"
    rng = np.random.default_rng(1)
    w, q, lam = rng.normal(size=4), rng.normal(size=2), rng.normal(size=2)
    for a, b in ((d.values(w, q), c.values(w, q)), ([d.gradient(w, q)], [c.gradient(w, q)]),
                 ([d.jacobian(w, q)], [c.jacobian(w, q)]), ([d.hessian(w, q, lam, 0.7)], [c.hessian(w, q, lam, 0.7)])):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(np.asarray(y), np.asarray(x), rtol=1e-13, atol=1e-14)
    # the compiled values can be differentiated (nlpsol does so when it is created)
    W = ca.MX.sym("W", 4)
    g = ca.Function("g", [W], [ca.gradient(c.values(W, q)[0], W)])(w)
    np.testing.assert_allclose(np.asarray(g).ravel(), np.asarray(d.gradient(w, q)).ravel(), rtol=1e-13)
    (_,), again = compiled_derivatives([_model()])
    assert again.cached == 1 and again.compiled == 0
    assert len(list(cache.glob("interval_*.so"))) == 1


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_a_cached_library_that_does_not_load_is_compiled_again(cache):
    """A cached library that does not load (truncated by a full disk, built elsewhere) is compiled again; in a new
    process, since one that has loaded a library keeps it under its name."""
    compiled_derivatives([_model()])
    (lib,) = cache.glob("interval_*.so")
    lib.write_bytes(b"not a shared library")
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); from test_compiled import _model; "
            "from hhv_nlp.ocp.compiled import compiled_derivatives; (c,), r = compiled_derivatives([_model()]); "
            "print(json.dumps([r.compiled, r.cached, r.interpreted, c.hessian.class_name()]))")
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)], capture_output=True, text=True,
                         check=True, env={**os.environ, "HHV_NLP_CACHE": str(cache)})
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [1, 0, 0, "External"]
    assert lib.read_bytes() != b"not a shared library"  # replaced by the library compiled again


def test_a_failing_compiler_leaves_the_models_interpreted(cache, monkeypatch):
    monkeypatch.setenv("CC", "false")  # a compiler that fails every compile
    (c,), report = compiled_derivatives([_model()])
    assert report.interpreted == 1 and report.compiled == 0 and report.reason.startswith("compile failed")
    assert c.hessian.class_name() != "External"
    assert not list(cache.glob("interval_*.so"))


def test_without_a_compiler_the_models_stay_interpreted(cache, no_compiler):
    d = _model()
    (c,), report = compiled_derivatives([d])
    assert report.interpreted == 1 and report.compiled == 0 and "no C compiler" in report.reason
    assert c is d


@pytest.mark.slow  # two envelope solves on 600 intervals
@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_envelope_method_gives_the_same_result_compiled_and_interpreted(fmtv_vehicle, fmtv_cycle, cache, monkeypatch,
                                                                       tmp_path):
    truck = build_truck(copy.deepcopy(fmtv_vehicle), fmtv_vehicle["design"])
    cycle = fmtv_cycle.window(0, MIN_INTERVALS + 100)  # long enough to be compiled
    fast = EnvelopeNLP(truck, cycle, "adiabatic", 0.5, 0.5, benchmark_options("envelope"))
    assert fast.compile_report.interpreted == 0 and fast.compile_report.compiled > 0
    a = fast.solve()
    empty = tmp_path / "no_bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("CC", raising=False)
    slow = EnvelopeNLP(truck, cycle, "adiabatic", 0.5, 0.5, benchmark_options("envelope"))
    assert slow.compile_report.interpreted == fast.compile_report.compiled
    b = slow.solve()
    assert b.total_cost == pytest.approx(a.total_cost, rel=1e-9)
    np.testing.assert_array_equal(b.gear, a.gear)
    assert any("virtual machine" in n for n in b.notes) and not any("virtual machine" in n for n in a.notes)
    short = EnvelopeNLP(truck, two_launches_cycle(), "adiabatic", 0.3, 0.3, benchmark_options("envelope"))
    assert short.compile_report is None  # a short cycle stays in the virtual machine: nothing to note
