import copy

import pytest

from hhv_nlp.cycles import load_cycle
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.problem import load_vehicle


@pytest.fixture(scope="session")
def fmtv_vehicle():
    return load_vehicle("fmtv")[1]


@pytest.fixture(scope="session")
def conventional_truck(fmtv_vehicle):
    d = dict(fmtv_vehicle["design"])
    d["engine_scale"] = 1.0
    return build_truck(copy.deepcopy(fmtv_vehicle), d)


@pytest.fixture(scope="session")
def fmtv_cycle():
    return load_cycle("fmtv")
