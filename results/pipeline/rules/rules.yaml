# Improved rules fitted to the pipeline's DP at its stage-1 design.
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
    - 8.1611
    - 9.6271
  - - 10.2178
    - 10.9505
    - 10.6859
    - 11.2361
    - 12.7032
    - 13.567
  - - 12.4567
    - 13.4541
    - 13.3567
    - 14.1248
    - 15.7108
    - 15.0601
  hysteresis_mps: 1.0
power_split:
  soc_low: 0.0
  soc_high: 0.0
  speed_limit_mps: 4.4704
  engine_load_fraction: 0.8
  motor_min_accel_mps2: 0.25
source:
  result: dp
  design:
    engine_scale: 0.9410322805476
    pm_displacement_l: 0.341103978968375
    pm_gear_ratio: 1.58903012514
    acc_fluid_volume_l: 112.5
    acc_gas_volume_min_l: 105.841374302294
    acc_gas_mass_kg: 30.225181843437
fit:
  traction_intervals: 1604
  gear_points: 1443
  gear_agreement_of_regions: 0.9715869715869716
  gear_agreement_with_hysteresis: 0.9577269577269577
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
    - true
    - false
  - - true
    - true
    - false
    - false
    - true
    - true
  mode_intervals:
    motor only: 161
    engine only: 1402
    assist: 41
    charging: 0
  charging_eligible_intervals: 1535
  charging_agreement: 1.0
  charging_load_fraction_fitted: false
  motor_decision_intervals: 931
  motor_agreement: 0.8893662728249194
  motor_min_accel_fitted_mps2: 0.4861400000000007
  calibration:
    accumulator_fidelity: adiabatic
    soc_initial: 0.5
    motor_min_accel_mps2_vs_charge_neutral_mpg:
    - - 0.4861400000000007
      - 7.004113918914467
    - - 0.0
      - 7.0593645695966325
    - - 0.05
      - 7.069661538841478
    - - 0.1
      - 7.070201528713617
    - - 0.15
      - 7.0715197990287795
    - - 0.2
      - 7.071910762448186
    - - 0.25
      - 7.074396742548337
    - - 0.3
      - 7.071877547190262
    - - 0.35
      - 7.0649062539216185
    - - 0.4
      - 7.041547029492719
    - - 0.45
      - 7.01196228120085
    - - 0.5
      - 6.996443610927029
    - - 0.55
      - 6.98945190723371
    - - 0.6
      - 6.990695045414355
