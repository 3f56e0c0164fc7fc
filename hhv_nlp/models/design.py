"""The design: the six variables of the paper's Table 1, their bounds and units, as a vector or by name.

A design is a value like a state. :class:`Design` holds the six numbers (or CasADi symbols) in the order of
:data:`DESIGN_NAMES`; :func:`truck_with_design` puts them into a :class:`~hhv_nlp.models.powertrain.Truck`, so
that every model function evaluated on that truck (engine map, pump/motor, accumulator) carries the design,
numerically or symbolically, and an NLP can differentiate through the plant with respect to it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

# Table 1 of the paper: design variables and their bounds.
DESIGN_BOUNDS: dict[str, tuple[float, float, str]] = {
    "engine_scale": (0.9, 1.1, "-"),
    "pm_displacement_l": (0.125, 0.5, "L/rev"),
    "pm_gear_ratio": (1.5, 3.0, "-"),
    "acc_fluid_volume_l": (10.0, 112.5, "L"),
    "acc_gas_volume_min_l": (62.0, 112.5, "L"),
    "acc_gas_mass_kg": (10.5, 31.5, "kg"),
}
DESIGN_NAMES: tuple[str, ...] = tuple(DESIGN_BOUNDS)


@dataclass(frozen=True)
class Design:
    """The six Table 1 variables in the units of their names (L, L/rev, kg, -); numbers or CasADi symbols."""

    engine_scale: Any
    pm_displacement_l: Any
    pm_gear_ratio: Any
    acc_fluid_volume_l: Any
    acc_gas_volume_min_l: Any
    acc_gas_mass_kg: Any

    @classmethod
    def from_mapping(cls, values: dict) -> Design:
        """From a mapping by name (a problem's ``design``); every one of the six names is needed."""
        missing = [n for n in DESIGN_NAMES if n not in values]
        if missing:
            raise KeyError(f"design: missing {', '.join(missing)}")
        return cls(*(values[n] for n in DESIGN_NAMES))

    @classmethod
    def from_vector(cls, x) -> Design:
        """From a vector in the order of :data:`DESIGN_NAMES` (a numpy array, a list, or a CasADi SX/MX)."""
        return cls(*(x[i] for i in range(len(DESIGN_NAMES))))

    def as_dict(self) -> dict:
        return {n: getattr(self, n) for n in DESIGN_NAMES}

    def as_vector(self) -> np.ndarray:
        """The six numbers in the order of :data:`DESIGN_NAMES` (numeric designs only)."""
        return np.array([float(getattr(self, n)) for n in DESIGN_NAMES])

    @staticmethod
    def bounds() -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) Table 1 bounds in the order of :data:`DESIGN_NAMES`."""
        return (np.array([DESIGN_BOUNDS[n][0] for n in DESIGN_NAMES]),
                np.array([DESIGN_BOUNDS[n][1] for n in DESIGN_NAMES]))


def design_of(truck) -> Design:
    """The design a truck was built with, in the units of the design names."""
    a = truck.accumulator
    return Design(truck.engine_scale, truck.pm_displacement_m3 * 1e3, truck.pm_gear_ratio,
                  a.fluid_volume_m3 * 1e3, a.gas_volume_min_m3 * 1e3, a.gas_mass_kg)


def truck_fields(design: Design) -> dict:
    """The :class:`~hhv_nlp.models.powertrain.Truck` fields a design sets, in SI units (numbers or symbols)."""
    from hhv_nlp.models.accumulator import AccumulatorDesign

    return {"engine_scale": design.engine_scale, "pm_displacement_m3": design.pm_displacement_l * 1e-3,
            "pm_gear_ratio": design.pm_gear_ratio,
            "accumulator": AccumulatorDesign(design.acc_fluid_volume_l * 1e-3, design.acc_gas_volume_min_l * 1e-3,
                                             design.acc_gas_mass_kg)}


def truck_with_design(truck, design: Design):
    """The same truck with ``design`` in place of its own (numbers or CasADi symbols): engine scale, PM
    displacement and box ratio, and the accumulator's fluid volume, minimum gas volume and gas mass.

    Quantities a solver derives from the design once (the box's stage per interval, the adiabatic fidelity's
    tabulated isentrope) are not recomputed: a solver that uses them takes them as data of the design it was
    built at.
    """
    return replace(truck, **truck_fields(design))
