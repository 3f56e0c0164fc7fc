# The benchmark NLP of problems/nlp_benchmark_collocation.yaml on the first 300 s of the duty cycle (cycle_window_s): the same
# problem as problems/dp_benchmark_part.yaml (docs/benchmark.md).
name: nlp_benchmark_part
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
cycle_window_s: [0, 300]    # the first 300 s (urban part): a size the NLP solves in minutes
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
  # after the clutch search, 16 passes of the window search (30-interval windows re-chosen at the costate
  # prices with the window's own SOC use held; docs/collocation.md)
  window_search_passes: 16
  window_search_length: 30
