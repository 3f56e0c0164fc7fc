# The benchmark problem of problems/nlp_benchmark.yaml (the problem of problems/dp_benchmark.yaml with task benchmark)
# solved by the envelope method (docs/envelope.md): the relaxation on the engine-path fuel
# envelope, rounding at its prices with the stored-energy budget held per braking-to-braking segment, and one
# integer solve with 5 controls per interval. Under half a minute on the full 2140 s cycle (measured run times in
# docs/benchmarks.md); clutch_search_passes > 0 adds the costate-priced clutch search after it (minutes, a few
# grams less: docs/envelope.md).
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
  envelope_rounding: braking  # the SOC budget of the rounding per braking-to-braking segment
  clutch_search_passes: 0      # no clutch search after the first integer solve
