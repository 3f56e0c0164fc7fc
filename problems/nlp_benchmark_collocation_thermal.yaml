# The benchmark NLP with the thermal accumulator (gas temperature a second state, wall heat transfer): the
# fidelity variant of problems/nlp_benchmark_collocation.yaml; problems/dp_benchmark_thermal.yaml poses it to the DP.
# The full 2140 s cycle takes about 1.5 h (measured run times in docs/benchmarks.md), so it has no stored result.
name: nlp_benchmark_collocation_thermal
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
  accumulator: thermal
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
  # the clutch continuation stops where it still converges on the full cycle (eps = 0.1 ends at its iteration
  # limit at an infeasible point); the time goes into a longer costate-priced clutch search (docs/collocation.md)
  clutch_smoothing: [0.3]
  clutch_search_passes: 40
  # as in nlp_benchmark_collocation.yaml: search re-solves capped at 1000 iterations, then the window search, each window
  # re-solved as its own NLP with 30 intervals either side
  clutch_search_max_iter: 1000
  window_search_passes: 100
  window_search_length: 30
  window_search_margin: 30
