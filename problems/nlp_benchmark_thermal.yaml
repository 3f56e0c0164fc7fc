# The benchmark NLP with the thermal accumulator (gas temperature a second state, wall heat transfer): the
# fidelity variant of problems/nlp_benchmark.yaml. The DP does not solve this fidelity yet (docs/benchmark.md).
# Known limitation (2026-12-14): on the full 2140 s cycle the relaxed solve does not converge within IPOPT's
# 3000 iterations (about 26 min) and the run ends with that status; the 300 s part (nlp_benchmark_part.yaml)
# solves in about 2.5 min. See docs/benchmark.md, "What is not done".
name: nlp_benchmark_thermal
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
  transcription: trapezoidal   # the DP's step rule; hermite_simpson for a 4th-order rule
  terminal: penalty
  alpha_kg: 50
