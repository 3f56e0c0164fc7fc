"""Physical models: pure functions of CasADi-compatible arguments (SX/MX/DM, floats or numpy arrays).

Models know nothing about solvers or YAML. Each equation lives in exactly one function here.
"""
