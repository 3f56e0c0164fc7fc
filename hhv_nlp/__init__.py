"""hhv_nlp: design and power-management optimisation of hydraulic hybrid trucks.

Layers (see docs/architecture.md): data -> models (CasADi-compatible pure functions) -> problem (YAML)
-> solvers (simulate, dp, ocp) -> results -> tasks (registry) -> cli.
"""

__version__ = "0.1.0"
