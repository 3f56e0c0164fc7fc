# The hybrid FMTV with the improved rules (paper §8, 8.34 mpg there) fitted to the DP benchmark at the Table 3 start-#1 design.
name: improved_rules
description: Hybrid FMTV, improved rules fitted to the DP benchmark, Table 3 start-#1 optimum design, thermal accumulator
task: simulate
vehicle: fmtv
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
controller: improved_rules
rules: ../results/extracted_rules/dp_benchmark_rules.yaml
soc:
  initial: 0.0
