# The optimal power-management benchmark (paper §8) as an IPOPT NLP, by the default envelope method
# (docs/envelope.md), at the Table 3 start-#1 design: the problem of problems/dp_benchmark_thermal.yaml (design, cycle,
# fidelity, SOC, terminal penalty) with task benchmark instead of dp. Change the cycle (a packaged name or a CSV
# file) and nothing else to pose the same problem on another cycle: on every whole followable cycle of the package
# where that DP has a result, the result ends within 0.5 % (adiabatic) and 1 % (thermal) of it (docs/benchmark.md,
# "Every cycle").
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
  terminal: penalty   # alpha (SOC_N - SOC_f)^2 added to the fuel, as the DP's
  alpha_kg: 50
