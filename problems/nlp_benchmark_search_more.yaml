# The search of problems/nlp_benchmark.yaml gone on: the integer problem with the gears and clutch of
# results/nlp_benchmark (written by `hhv-nlp solve problems/nlp_benchmark.yaml`) re-solved, then 20 more
# clutch-search passes and 30 passes of the window search (30-interval windows whose clutch and strokes are
# re-chosen at the costate prices with the window's SOC use held), each re-solve capped at 1000 IPOPT
# iterations (its last iterate kept if feasible). The same problem (design, cycle, fidelity, SOC, terminal
# penalty) as nlp_benchmark.yaml and dp_benchmark.yaml; the time it adds is in docs/benchmarks.md, the result
# in docs/benchmark.md.
name: nlp_benchmark_search_more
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
  transcription: trapezoidal
  terminal: penalty
  alpha_kg: 50
  acceptable_tol: 1.0e-2
  acceptable_obj_change_tol: 1.0e-7
  max_iter: 5000
  search_from: ../results/nlp_benchmark
  clutch_search_passes: 20
  clutch_search_max_iter: 1000
  window_search_passes: 30
  window_search_length: 30
