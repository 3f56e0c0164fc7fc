# The simultaneous co-design (task codesign, docs/codesign.md) on the FMTV duty cycle: the six Table 1
# variables and the power management in the envelope method's NLP, the engine scale bounded below by the Table 2
# requirements' own NLPs, from the Table 3 start-#1 design; checked by the performance NLPs, the DP and ±2 % re-solves
# at the optimum, and driven by the baseline rules and by the improved rules fitted to the DP benchmark.
name: codesign
task: codesign
powertrain: hybrid
design:
  engine_scale: 0.94
  pm_gear_ratio: 2.12
  pm_displacement_l: 0.38
  acc_gas_volume_min_l: 105.1
  acc_gas_mass_kg: 24.7
  acc_fluid_volume_l: 111.9
controller: improved_rules
rules: ../results/extracted_rules/dp_benchmark_rules.yaml
cycle: fmtv
model:
  accumulator: adiabatic
soc:
  initial: 0.5
  final: 0.5
