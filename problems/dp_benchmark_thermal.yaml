# The DP benchmark with the thermal accumulator: two states (SOC, gas temperature) on a 101 x 21 grid, wall heat
# transfer; the gas starts at ambient. The same problem as problems/nlp_benchmark_thermal.yaml.
name: dp_benchmark_thermal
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
model:
  accumulator: thermal
soc:
  initial: 0.5
  final: 0.5
solver:
  soc_points: 101
  stroke_points: 41
  terminal: penalty
  alpha_kg: 50
  temperature_points: 21
