# The benchmark of problems/dp_benchmark.yaml on the first 300 s of the duty cycle (cycle_window_s), the part on
# which the NLP is compared with it (problems/nlp_benchmark_part.yaml; docs/benchmark.md).
name: dp_benchmark_part
task: dp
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
  soc_points: 201
  stroke_points: 41
  terminal: penalty
  alpha_kg: 50
  sweep_soc_points: [51, 101, 201, 401, 801]
