# problems/nlp_benchmark_collocation.yaml with the engine map convex in torque (engine.map_fit: convex,
# docs/models.md §2): the same problem for the DP and the NLP on that engine model (docs/benchmark.md,
# "On the convex engine map"; docs/collocation.md). Only the name, the vehicle override and the warm start differ
# from the data-map file: from the default start the full cycle's relaxed solve ends in Restoration_Failed after
# 1128 iterations, from the baseline rules it converges in 527. About 14 min: no stored result.
name: nlp_benchmark_convex
vehicle_overrides:
  engine.map_fit: convex
task: benchmark
powertrain: hybrid
design:
  engine_scale: 0.94
  pm_gear_ratio: 2.12
  pm_displacement_l: 0.38
  acc_gas_volume_min_l: 105.1
  acc_gas_mass_kg: 24.7
  acc_fluid_volume_l: 111.9
cycle: fmtv
model:
  accumulator: adiabatic
soc:
  initial: 0.5
  final: 0.5
solver:
  method: collocation   # relaxed gears and clutch, continuation, rounding, searches (docs/collocation.md)
  transcription: trapezoidal   # the DP's step rule; hermite_simpson for a 4th-order rule
  terminal: penalty
  alpha_kg: 50
  # the full cycle converges slowly (docs/collocation.md): stop each solve at IPOPT's acceptable level once the
  # objective changes by less than 1e-7 (relative) over 15 iterations, and allow 5000 iterations
  acceptable_tol: 1.0e-2
  acceptable_obj_change_tol: 1.0e-7
  max_iter: 5000
  warm_start: rules
