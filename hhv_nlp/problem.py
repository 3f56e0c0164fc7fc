"""Problem files: YAML -> validated :class:`Problem`, and vehicle files -> :class:`~hhv_nlp.models.powertrain.Truck`.

Paths inside a problem file (vehicle, cycle, output) are relative to that file. Every error names the file,
the key, what was expected and the allowed range (Table 1 bounds for the design variables).
"""

from __future__ import annotations

import copy
import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hhv_nlp.cycles import BUILTIN_CYCLES, Cycle, CycleError, load_cycle
from hhv_nlp.data import data_path
from hhv_nlp.models.accumulator import FIDELITIES
from hhv_nlp.models.design import DESIGN_BOUNDS
from hhv_nlp.models.engine import MAP_FITS, MAP_SCALINGS, RPM, ZERO_LOAD_FUELS, EngineMapData, map_scales
from hhv_nlp.schema import REQUIRED, Field, ProblemError, short, validate
from hhv_nlp.tasks import TASKS
from hhv_nlp.yaml_input import read_yaml

DESIGN_SPEC = {k: Field("number", None, lo, hi, unit=u) for k, (lo, hi, u) in DESIGN_BOUNDS.items()}

N = Field("number")
POS = Field("number", lo=0.0)
EFF = Field("number", lo=0.0, hi=1.0)

VEHICLE_SPEC: dict[str, Any] = {
    "name": Field("str", "vehicle"),
    "vehicle": {
        "sprung_mass_kg": Field("number", lo=1.0),
        "unsprung_masses_kg": Field("numbers", lo=0.0, min_length=1),
        "wheel_radius_m": Field("number", lo=0.1, hi=2.0),
        "drag_coefficient": Field("number", lo=0.0, hi=3.0),
        "frontal_area_m2": Field("number", lo=0.0, hi=30.0),
        "wheel_inertia_kg_m2": POS,
        "air_density_kg_m3": Field("number", lo=0.5, hi=1.5),
        "rolling_resistance": Field("mapping"),
        "accessory_power_w": Field("number", lo=0.0, hi=50e3),
    },
    "engine": {
        "rated_power_kw": Field("number", lo=10.0, hi=2000.0),
        "map_scaling": Field("str", "speed_and_torque", choices=MAP_SCALINGS),
        "idle_speed_rpm": Field("number", lo=300.0, hi=1500.0),
        "rated_speed_rpm": Field("number", lo=1000.0, hi=5000.0),
        "high_idle_speed_rpm": Field("number", lo=1000.0, hi=6000.0),
        "inertia_kg_m2": POS,
        "fuel_lhv_j_kg": Field("number", lo=1e6),
        "fuel_density_kg_l": Field("number", lo=0.5, hi=1.2),
        "fuel_cut_overrun": Field("bool", False),
        "map_smoothing": Field("number", 1e-6, lo=0.0, hi=1e-2),
        "map_fit": Field("str", "spline", choices=MAP_FITS),
        "zero_load_fuel": Field("str", "friction", choices=ZERO_LOAD_FUELS),
        "displacement_l": Field("number", 7.2, lo=0.5, hi=50.0),
        "stroke_mm": Field("number", 127.0, lo=30.0, hi=500.0),
    },
    "transmission": {
        "gear_ratios": Field("numbers", lo=0.1, hi=20.0, min_length=1),
        "gear_efficiencies": Field("numbers", lo=0.5, hi=1.0, min_length=1),
        "final_drive_ratio": Field("number", lo=0.5, hi=30.0),
        "final_drive_efficiency": Field("number", lo=0.5, hi=1.0),
        "neutral_while_moving": Field("bool", True),
    },
    "torque_converter": {
        "speed_ratio": Field("numbers", lo=0.0, hi=1.0, min_length=3, increasing=True),
        "torque_ratio": Field("numbers", lo=0.5, hi=5.0, min_length=3),
        "capacity_factor": Field("numbers", lo=0.1, hi=100.0, min_length=3),
    },
    "shift_schedule": {
        "pedal": Field("numbers", lo=0.0, hi=1.0, min_length=2, increasing=True),
        "upshift_rpm": Field("numbers", lo=300.0, hi=6000.0, min_length=2),
        "downshift_rpm": Field("numbers", lo=300.0, hi=6000.0, min_length=2),
    },
    "pump_motor": {
        "C_s": POS, "C_st": POS, "C_v": POS, "C_f": Field("number", lo=0.0, hi=0.5), "C_h": POS,
        "bulk_modulus_pa": Field("number", lo=1e8),
        "viscosity_pa_s": Field("number", lo=1e-4, hi=1.0),
        "density_kg_m3": Field("number", lo=500.0, hi=1200.0),
        "group_speed_unit": Field("str", "rpm", choices=("rpm", "rad_s")),
        "speed_limit_rpm_ref": Field("number", lo=100.0),
        "speed_limit_displacement_ref_l": Field("number", lo=0.01),
        "box_efficiency": Field("number", lo=0.5, hi=1.0),
    },
    "accumulator": {
        "foam_mass_kg": POS, "foam_cp_j_kgk": POS, "wall_conductance_w_k": POS,
        "ambient_temperature_k": Field("number", lo=200.0, hi=400.0),
        "max_pressure_bar": Field("number", lo=10.0, hi=1000.0),
    },
    "reservoir": {
        "kind": Field("str", "constant", choices=("constant", "gas")),
        "pressure_bar": Field("number", lo=0.5, hi=50.0),
        "gas_volume_l": Field("number", 150.0, lo=1.0),
    },
    "design": DESIGN_SPEC,
}

NAME_PATTERN = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}")
CONTROLLERS = ("stock", "baseline_rules", "improved_rules")

PROBLEM_SPEC: dict[str, Any] = {
    "name": Field("str"),
    "description": Field("str", ""),
    "task": Field("str", choices=tuple(TASKS)),
    "vehicle": Field("path", "fmtv"),
    "vehicle_overrides": Field("mapping", {}),
    "powertrain": Field("str", "conventional", choices=("conventional", "hybrid")),
    "design": DESIGN_SPEC,
    "cycle": Field("path", "fmtv"),
    "cycle_window_s": Field("numbers", None, lo=0.0, length=2, increasing=True),
    "model": {
        "accumulator": Field("str", "thermal", choices=FIDELITIES),
        "reservoir": Field("str", None, choices=("constant", "gas")),
    },
    "controller": Field("str", None, choices=CONTROLLERS),
    "rules": Field("path", None),  # the improved rules' file (hhv-nlp extract-rules), with controller: improved_rules
    "soc": {
        "initial": Field("number", 0.0, lo=0.0, hi=1.0),
        "final": Field("number", None, lo=0.0, hi=1.0),
    },
    "solver": Field("mapping", {}),
    "output": Field("path", None),
}


@dataclass
class Problem:
    """A validated problem. ``vehicle`` is the validated vehicle mapping with overrides applied."""

    name: str
    task: str
    source: Path
    vehicle_name: str  # the vehicle file as resolved
    vehicle: dict
    powertrain: str
    design: dict[str, float]
    cycle_spec: str
    cycle: Cycle
    accumulator_fidelity: str
    controller: str
    solver: dict
    output: Path
    soc_initial: float = 0.0
    soc_final: float | None = None
    description: str = ""
    file_hash: str = ""
    raw: dict = field(default_factory=dict)
    vehicle_spec: str = "fmtv"  # as the problem file names it: a built-in name or a path relative to the file
    cycle_path: Path | None = None  # the cycle's CSV file when it is not a built-in cycle
    rules: Any = None  # ImprovedRules of controller: improved_rules
    rules_path: Path | None = None
    rules_hash: str = ""


def load_vehicle(spec: str, base_dir: Path | None = None, overrides: dict | None = None,
                 origin: str = "") -> tuple[str, dict]:
    """Load and validate a vehicle file (built-in name 'fmtv' or a path), applying dotted-key overrides."""
    if spec == "fmtv":
        path = data_path("vehicles", "fmtv.yaml")
    else:
        path = Path(spec)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.exists():
            raise ProblemError(f"{origin}: key 'vehicle': file {path} not found (built-in vehicles: fmtv)")
    data, _ = read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ProblemError(f"{path}: expected a mapping of keys at the top level, got {type(data).__name__}")
    data = copy.deepcopy(data)
    for dotted, value in (overrides or {}).items():
        key = short(str(dotted))[1:-1]
        parts = str(dotted).split(".")
        node = data
        node_spec: Any = VEHICLE_SPEC
        for i, p in enumerate(parts[:-1]):
            if not isinstance(node_spec, dict) or p not in node_spec or not isinstance(node_spec[p], dict):
                raise ProblemError(f"{origin}: key 'vehicle_overrides.{key}': no such vehicle parameter group "
                                   f"{short(p)}")
            node_spec = node_spec[p]
            child = node.get(p)
            if child is None:
                child = node[p] = {}
            if not isinstance(child, dict):
                raise ProblemError(f"{path}: key '{'.'.join(parts[:i + 1])}': expected a mapping of keys, got "
                                   f"{short(child)} (vehicle_overrides.{key} from {origin} cannot apply)")
            node = child
        if not isinstance(node_spec, dict) or parts[-1] not in node_spec:
            raise ProblemError(f"{origin}: key 'vehicle_overrides.{key}': no such vehicle parameter")
        node[parts[-1]] = value
    where = f"{path}" if not overrides else f"{path} (with vehicle_overrides from {origin})"
    v = validate(data, VEHICLE_SPEC, where)
    _check_vehicle_consistency(v, where)
    return str(path), v


def _check_vehicle_consistency(v: dict, src: str) -> None:
    tr = v["transmission"]
    if len(tr["gear_ratios"]) != len(tr["gear_efficiencies"]):
        raise ProblemError(f"{src}: key 'transmission.gear_efficiencies': expected one efficiency per gear "
                           f"({len(tr['gear_ratios'])}), got {len(tr['gear_efficiencies'])}")
    if any(b >= a for a, b in zip(tr["gear_ratios"], tr["gear_ratios"][1:], strict=False)):
        raise ProblemError(f"{src}: key 'transmission.gear_ratios': expected decreasing ratios (1st gear first)")
    tc = v["torque_converter"]
    if not len(tc["speed_ratio"]) == len(tc["torque_ratio"]) == len(tc["capacity_factor"]):
        raise ProblemError(f"{src}: key 'torque_converter': speed_ratio, torque_ratio and capacity_factor "
                           "must have the same length")
    ss = v["shift_schedule"]
    if not len(ss["pedal"]) == len(ss["upshift_rpm"]) == len(ss["downshift_rpm"]):
        raise ProblemError(f"{src}: key 'shift_schedule': pedal, upshift_rpm and downshift_rpm must have the same "
                           "length")
    if any(d >= u for d, u in zip(ss["downshift_rpm"], ss["upshift_rpm"], strict=True)):
        raise ProblemError(f"{src}: key 'shift_schedule.downshift_rpm': expected each value below the upshift "
                           "line (hysteresis)")
    e = v["engine"]
    if not e["idle_speed_rpm"] < e["rated_speed_rpm"] < e["high_idle_speed_rpm"]:
        raise ProblemError(f"{src}: key 'engine': expected idle_speed_rpm < rated_speed_rpm < high_idle_speed_rpm")
    data = EngineMapData.load()
    a, _ = map_scales(data, e["rated_power_kw"] * 1e3, e["rated_speed_rpm"] * RPM, e["map_scaling"])
    curve_end_rpm = a * data.speed_rad_s[-1] / RPM
    if not e["high_idle_speed_rpm"] > curve_end_rpm:
        raise ProblemError(f"{src}: key 'engine.high_idle_speed_rpm': expected above {curve_end_rpm:.0f} rpm, the "
                           f"end of the measured full-load curve at this rating, got {e['high_idle_speed_rpm']:g}")
    rr = v["vehicle"]["rolling_resistance"]
    if "default" not in rr:
        raise ProblemError(f"{src}: key 'vehicle.rolling_resistance.default': missing (used for cycles without "
                           "segments)")
    for k, val in rr.items():
        if not isinstance(val, (int, float)) or isinstance(val, bool) or not 0.0 <= val <= 0.2:
            raise ProblemError(f"{src}: key 'vehicle.rolling_resistance.{k}': expected a number in [0, 0.2], "
                               f"got {val!r}")
    for k, val in v["design"].items():
        if val is None:
            raise ProblemError(f"{src}: missing required key 'design.{k}'")


def load_problem(path: str | Path) -> Problem:
    """Read, validate and resolve a problem file. Raises :class:`ProblemError` with a one-line message."""
    path = Path(path)
    data, text = read_yaml(path)
    src = str(path)
    if not isinstance(data, dict):
        raise ProblemError(f"{src}: expected a mapping of keys at the top level, got {type(data).__name__}")
    p = validate(data, PROBLEM_SPEC, src)
    if not NAME_PATTERN.fullmatch(p["name"]):
        raise ProblemError(f"{src}: key 'name': expected a plain name (letters, digits, '_', '-' and '.', at most "
                           f"100 characters, not starting with '.'; it names the folder results/<name>/), got "
                           f"{short(p['name'])}")
    base = path.resolve().parent
    vpath, vehicle = load_vehicle(p["vehicle"], base, p["vehicle_overrides"], src)
    design = dict(vehicle["design"])
    if p["powertrain"] == "conventional":
        design["engine_scale"] = 1.0  # the stock engine; the vehicle file's design block is the hybrid's
    design.update({k: v for k, v in p["design"].items() if v is not None})
    if p["powertrain"] == "conventional":
        extra = [k for k, v in p["design"].items() if v is not None and k != "engine_scale"]
        if extra:
            raise ProblemError(f"{src}: key 'design.{extra[0]}': a conventional powertrain has no hybrid design "
                               "variables (only engine_scale)")
    if p["model"]["reservoir"] is not None:
        vehicle["reservoir"]["kind"] = p["model"]["reservoir"]
    try:
        cycle = load_cycle(p["cycle"], base)
    except CycleError as exc:
        raise ProblemError(f"{src}: key 'cycle': {exc}") from None
    if p["cycle_window_s"] is not None:
        try:
            cycle = cycle.window(*p["cycle_window_s"])
        except CycleError as exc:
            raise ProblemError(f"{src}: key 'cycle_window_s': {exc}") from None
    _check_segments(cycle, vehicle, src, p["cycle"])
    if p["powertrain"] == "hybrid":
        _check_pressure_limit(vehicle, design, src)
    if p["output"] is not None:
        out = Path(p["output"])
        out = out if out.is_absolute() else base / out
    else:
        out = Path("results") / p["name"]
    controller = p["controller"] or ("stock" if p["powertrain"] == "conventional" else "baseline_rules")
    if p["powertrain"] == "conventional" and controller != "stock":
        raise ProblemError(f"{src}: key 'controller': a conventional powertrain uses the stock shift schedule "
                           f"(controller: stock), got {controller!r}")
    if p["powertrain"] == "hybrid" and p["task"] == "simulate" and controller == "stock":
        raise ProblemError(f"{src}: key 'controller': a hybrid simulation needs a power-management controller "
                           "(baseline_rules or improved_rules)")
    rules, rules_path, rules_hash = _load_rules(p, controller, vehicle, base, src)
    solver = TASKS[p["task"]].options(p, design, src, base, cycle)
    return Problem(name=p["name"], task=p["task"], source=path, vehicle_name=vpath, vehicle=vehicle,
                   powertrain=p["powertrain"], design=design, cycle_spec=p["cycle"], cycle=cycle,
                   accumulator_fidelity=p["model"]["accumulator"], controller=controller, solver=solver,
                   soc_initial=p["soc"]["initial"], soc_final=p["soc"]["final"],
                   output=out, description=p["description"], file_hash=hashlib.sha256(text.encode()).hexdigest(),
                   raw=data, vehicle_spec=p["vehicle"],
                   cycle_path=None if p["cycle"] in BUILTIN_CYCLES else (base / p["cycle"]).resolve(),
                   rules=rules, rules_path=rules_path, rules_hash=rules_hash)


def _load_rules(p: dict, controller: str, vehicle: dict, base: Path, src: str):
    """(rules, their file, its sha256) of ``controller: improved_rules``; (None, None, "") otherwise."""
    if controller != "improved_rules":
        if p["rules"] is not None:
            raise ProblemError(f"{src}: key 'rules': a rules file goes with controller: improved_rules "
                               f"(the controller is {controller})")
        return None, None, ""
    if p["rules"] is None:
        raise ProblemError(f"{src}: key 'rules': controller: improved_rules needs its rules file (write one with "
                           "hhv-nlp extract-rules RESULT_DIR --out FILE)")
    from hhv_nlp.control.improved_rules import read_rules

    path = Path(p["rules"])
    path = (path if path.is_absolute() else base / path).resolve()
    rules = read_rules(path, len(vehicle["transmission"]["gear_ratios"]), f"{src}: key 'rules'")
    return rules, path, hashlib.sha256(path.read_bytes()).hexdigest()


def _check_pressure_limit(vehicle: dict, design: dict, src: str) -> None:
    """The accumulator's pressure limit must lie above its precharge pressure (the empty accumulator at ambient
    temperature): below it no state of charge is allowed at all, and every solver would report nonsense."""
    from hhv_nlp.models import accumulator as acc
    from hhv_nlp.models.design import Design, truck_fields

    d = truck_fields(Design.from_mapping(design))["accumulator"]
    th = acc.AccumulatorThermal(ambient_temperature_k=vehicle["accumulator"]["ambient_temperature_k"])
    p0_bar = float(acc.precharge_pressure(d, th)) / 1e5
    p_max = vehicle["accumulator"]["max_pressure_bar"]
    if p_max <= p0_bar:
        raise ProblemError(f"{src}: key 'accumulator.max_pressure_bar' (vehicle file or vehicle_overrides): "
                           f"{p_max:g} bar is not above the precharge pressure of this design, {p0_bar:.1f} bar "
                           "(the empty accumulator at ambient temperature): no state of charge would be allowed")


def _check_segments(cycle: Cycle, vehicle: dict, src: str, spec: str) -> None:
    rr = vehicle["vehicle"]["rolling_resistance"]
    for seg in set(cycle.segment.tolist()):
        if seg not in rr and seg != "default":
            raise ProblemError(f"{src}: key 'cycle': segment {seg!r} of cycle {spec!r} has no rolling resistance "
                               f"in the vehicle file (known: {', '.join(rr)})")


__all__ = ["Problem", "ProblemError", "load_problem", "load_vehicle", "DESIGN_BOUNDS", "BUILTIN_CYCLES",
           "REQUIRED"]
