# The benchmark problem of problems/nlp_benchmark.yaml (the problem of problems/dp_benchmark.yaml with task benchmark)
# solved by the envelope method (docs/benchmark.md, "The envelope method"): the relaxation on the engine-path fuel
# envelope, rounding at its prices, integer solves with 5 controls per interval, then the costate-priced clutch
# search. Minutes on the full 2140 s cycle instead of the collocation method's hour and a half (measured run
# times in docs/benchmarks.md).
name: nlp_benchmark_envelope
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
  method: envelope
  envelope_torque_points: 161  # PM torques of each interval's engine-path fuel table
  transcription: trapezoidal   # the DP's step rule
  terminal: penalty
  alpha_kg: 50
  # every solve stops at IPOPT's acceptable level once the objective changes by less than 1e-7 (relative) over
  # 15 iterations
  acceptable_tol: 1.0e-2
  acceptable_obj_change_tol: 1.0e-7
  max_iter: 3000
  # the clutch search: moves of up to 0.1 summed SOC change at first (up to 0.4 once the prices hold), each
  # checked by an integer re-solve that is abandoned after 250 iterations (a move that needs more is not taken)
  clutch_search_passes: 30
  clutch_search_trust: 0.1
  clutch_search_max_iter: 250
