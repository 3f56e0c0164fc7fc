# The hybrid FMTV with the paper's baseline rules (§6) at the Table 3 start-#1 optimum (paper: 7.6 mpg, +21 %).
name: baseline_rules
description: Hybrid FMTV, baseline rules, Table 3 start-#1 optimum design, thermal accumulator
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
controller: baseline_rules
soc:
  initial: 0.0
