import copy

import pytest

from hhv_nlp.cycles import load_cycle
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.problem import load_vehicle


@pytest.fixture(scope="session")
def fmtv_vehicle():
    return load_vehicle("fmtv")[1]


@pytest.fixture(scope="session")
def no_neutral_vehicle(fmtv_vehicle):
    """The FMTV vehicle without neutral while moving (vehicle option ``transmission.neutral_while_moving``): the
    model of the collocation tests whose measured figures were taken on it, and of the DP runs they are checked
    against."""
    v = copy.deepcopy(fmtv_vehicle)
    v["transmission"]["neutral_while_moving"] = False
    return v


@pytest.fixture(scope="session")
def no_neutral_truck(no_neutral_vehicle):
    return build_truck(copy.deepcopy(no_neutral_vehicle), no_neutral_vehicle["design"])


@pytest.fixture(scope="session")
def hybrid_truck(fmtv_vehicle):
    """The FMTV hybrid at the vehicle file's design (Table 3 start #1)."""
    return build_truck(copy.deepcopy(fmtv_vehicle), fmtv_vehicle["design"])


@pytest.fixture(scope="session")
def thermal_dp_on_launches(no_neutral_truck, launch_cycle):
    """The 201 x 21 thermal DP on the two-launch cycle, SOC 0.3 -> 0.3 (for the tests of both NLP methods; without
    neutral while moving, the model of their measured figures).

    One of the costliest fixtures (43 s of the whole run on a loaded 2-core machine): a test that uses it is marked
    ``slow``."""
    from hhv_nlp.dp import DPOptions, solve_dp

    return solve_dp(no_neutral_truck, launch_cycle, "thermal", 0.3, 0.3, DPOptions(soc_points=201,
                                                                                   temperature_points=21))


@pytest.fixture(scope="session")
def conventional_truck(fmtv_vehicle):
    d = dict(fmtv_vehicle["design"])
    d["engine_scale"] = 1.0
    return build_truck(copy.deepcopy(fmtv_vehicle), d)


@pytest.fixture(scope="session")
def fmtv_cycle():
    return load_cycle("fmtv")


@pytest.fixture(scope="session")
def launch_cycle():
    """0 -> 12 m/s at 0.8 m/s^2, 8 s cruise, brake at 1 m/s^2, stop; twice (77 one-second intervals)."""
    from hhv_nlp.cycles import two_launches_cycle

    return two_launches_cycle()


@pytest.fixture
def solve_cli(tmp_path):
    """Write a problem file, run ``hhv-nlp solve`` on it into ``tmp_path/res``; returns (summary, output folder)."""
    import json

    from hhv_nlp.cli import main

    def run(text: str):
        prob = tmp_path / "problem.yaml"
        prob.write_text(text)
        out = tmp_path / "res"
        assert main(["solve", str(prob), "--out", str(out), "--quiet"]) == 0
        return json.loads((out / "summary.json").read_text()), out

    return run
