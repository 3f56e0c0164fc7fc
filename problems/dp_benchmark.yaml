# The optimal power-management benchmark by dynamic programming (paper §8) at the Table 3 start-#1 design.
# DP solves the one-state accumulator models (isothermal, adiabatic) in this version; SOC starts and must end
# at 0.5 (terminal penalty alpha (SOC_N - SOC_f)^2).
name: dp_benchmark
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
  accumulator: adiabatic
soc:
  initial: 0.5
  final: 0.5
solver:
  soc_points: 201
  stroke_points: 41
  terminal: penalty
  alpha_kg: 50
  sweep_soc_points: [51, 101, 201, 401]
