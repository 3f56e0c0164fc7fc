# Improved rules (paper §8) fitted to results/dp_benchmark by
#   hhv-nlp extract-rules results/dp_benchmark --out results/extracted_rules/dp_benchmark_rules.yaml
# Do not edit by hand: regenerate with the command above.
kind: improved_rules
shift_map:
  demand_fraction:
  - 0.05
  - 0.15
  - 0.275
  - 0.425
  - 0.6
  - 0.85
  upshift_speed_mps:
  - - 1.5849
    - 2.0
    - 1.7345
    - 1.8342
    - 2.0171
    - 2.3496
  - - 2.6243
    - 2.7344
    - 2.872
    - 3.0372
    - 3.34
    - 3.8906
  - - 4.9089
    - 5.1148
    - 5.3723
    - 5.6812
    - 6.2476
    - 7.2775
  - - 6.9408
    - 7.47
    - 7.6125
    - 7.8567
    - 8.5417
    - 9.6271
  - - 10.2178
    - 10.8691
    - 10.7063
    - 11.2361
    - 11.6472
    - 12.0221
  - - 12.4567
    - 13.4541
    - 13.3567
    - 14.1248
    - 15.9549
    - 13.6666
  hysteresis_mps: 1.0
power_split:
  soc_low: 0.0
  soc_high: 0.0
  speed_limit_mps: 4.4704
  engine_load_fraction: 0.8
  motor_min_accel_mps2: 0.25
source:
  result: results/dp_benchmark
  problem_file: problems/dp_benchmark.yaml
  problem_sha256: d7b864a286464052fa3b978b3687fad3868a82a93f1e6ab23e857606d80374c9
  controller: dynamic programming
  fuel_kg: 7.377707436839593
  design:
    engine_scale: 0.94
    pm_gear_ratio: 2.12
    pm_displacement_l: 0.38
    acc_gas_volume_min_l: 105.1
    acc_gas_mass_kg: 24.7
    acc_fluid_volume_l: 111.90000000000002
fit:
  traction_intervals: 1604
  gear_points: 1447
  gear_agreement_of_regions: 0.967519004837595
  gear_agreement_with_hysteresis: 0.9530062197650311
  moved_knots:
  - - false
    - true
    - false
    - false
    - false
    - false
  - - false
    - false
    - false
    - false
    - false
    - false
  - - false
    - false
    - false
    - false
    - false
    - false
  - - true
    - true
    - true
    - true
    - true
    - false
  - - true
    - true
    - true
    - true
    - false
    - true
  - - true
    - true
    - false
    - false
    - true
    - true
  mode_intervals:
    motor only: 157
    engine only: 1402
    assist: 45
    charging: 0
  charging_eligible_intervals: 1532
  charging_agreement: 1.0
  charging_load_fraction_fitted: false
  motor_decision_intervals: 763
  motor_agreement: 0.8532110091743119
  motor_min_accel_fitted_mps2: 0.4123399999999986
  calibration:
    accumulator_fidelity: adiabatic
    soc_initial: 0.5000000000000002
    motor_min_accel_mps2_vs_charge_neutral_mpg:
    - - 0.4123399999999986
      - 6.990909225411234
    - - 0.0
      - 7.020152452991182
    - - 0.05
      - 7.037376652690713
    - - 0.1
      - 7.037749110439212
    - - 0.15
      - 7.0388214378735565
    - - 0.2
      - 7.038986794844083
    - - 0.25
      - 7.041277058832272
    - - 0.3
      - 7.037710170989482
    - - 0.35
      - 7.028251915179425
    - - 0.4
      - 7.006120716471664
    - - 0.45
      - 6.975062637868203
    - - 0.5
      - 6.959356572542345
    - - 0.55
      - 6.951388027013484
    - - 0.6
      - 6.9511592998915726
