# FMTV 5-ton cargo truck, 6x6, parallel hydraulic hybrid with post-transmission pump/motor.
# Numbers marked [A] are from the appendix of Filipi et al. (2004); [C] are documented choices for what the
# paper does not give (docs/models.md explains each); [K] are calibrated to the paper's 6.27 mpg conventional
# baseline (docs/calibration.md). Units are SI unless the key names another unit.
name: FMTV 5-ton cargo, 6x6
vehicle:
  sprung_mass_kg: 11532               # [A]
  unsprung_masses_kg: [1330.9, 1330.9, 1127.8]  # [A] rear 1, rear 2, front
  wheel_radius_m: 0.572               # [A]
  drag_coefficient: 0.75              # [A]
  frontal_area_m2: 7.43               # [A]
  wheel_inertia_kg_m2: 120.0          # [C] six wheels and tyres (395/85R20), 20 kg m^2 each
  air_density_kg_m3: 1.2              # [C]
  rolling_resistance:                 # per duty-cycle segment; 'default' for cycles without segments
    default: 0.0094                   # [C] ADVISOR heavy-vehicle tyre on pavement
    primary: 0.0094                   # [C] paved primary road
    secondary: 0.01201                # [K] loose, rough surface (calibrated factor 1.0008 on 0.012)
    cross_country: 0.02002            # [K] off road (same factor on 0.02)
  accessory_power_w: 3000.0           # [C] fan, compressor, alternator, steering pump (a few kW - 15 kW)
engine:
  rated_power_kw: 246                 # [A] 246 kW @ 2400 rpm
  rated_speed_rpm: 2400               # [A]
  map_scaling: speed_and_torque       # [C] the map's peak power (205.7 kW @ 2180 rpm) onto the rating
  idle_speed_rpm: 700                 # [C] Caterpillar's default low idle for the 3126E (docs/models.md)
  high_idle_speed_rpm: 2800           # [C] governor from the end of the measured curve (2642 rpm) to here
  displacement_l: 7.2                 # Caterpillar 3126E, 110 x 127 mm, 6 cylinders
  stroke_mm: 127.0
  zero_load_fuel: friction            # [C] Chen-Flynn friction fitted to the lowest measured loads
  inertia_kg_m2: 1.5                  # [C] crank, flywheel and converter pump
  fuel_lhv_j_kg: 42.78e+6             # ADVISOR map file
  fuel_density_kg_l: 0.839            # ADVISOR map file
  fuel_cut_overrun: false             # [C] true: dragged to closed throttle with no fuel (DP, rules; docs/models.md)
  map_smoothing: 1.0e-6               # [C] least-squares spline factor per grid point, (g/s)^2
  map_fit: spline                     # [C] spline (of the data) | convex (convex in torque per speed, docs/models.md)
transmission:
  gear_ratios: [6.929, 4.1846, 2.2371, 1.6911, 1.2, 0.8998, 0.783]                  # [A]
  gear_efficiencies: [0.9661, 0.9743, 0.9767, 0.9788, 0.985, 0.9772, 0.9761]      # [A]
  final_drive_ratio: 7.8              # [A]
  final_drive_efficiency: 0.8944      # [A]
  neutral_while_moving: true          # [C] true: neutral (engine idling) while the PM drives or brakes (docs/models.md)
torque_converter:                     # [C] generic heavy-duty converter; open in 1st gear, locked above
  speed_ratio:     [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95]
  torque_ratio:    [2.0, 1.88, 1.76, 1.64, 1.52, 1.40, 1.28, 1.16, 1.04, 1.0, 1.0, 1.0]
  capacity_factor: [5.1, 5.1, 5.12, 5.15, 5.2, 5.3, 5.45, 5.7, 6.3, 7.0, 8.5, 12.5]  # rad/s per sqrt(N m)
shift_schedule:                       # [C] stock schedule: engine-speed lines against pedal, with hysteresis
  pedal: [0.0, 0.5, 1.0]
  upshift_rpm: [1400, 1700, 2300]
  downshift_rpm: [900, 1100, 1400]
pump_motor:                           # Wilson/Pourmovahed loss model, eqs. (4)-(9)
  C_s: 3.647e-8                       # [A] laminar leakage
  C_st: 4.2e-4                        # [A] turbulent leakage
  C_v: 1227.0                         # [A] viscous drag
  C_f: 0.0384                         # [A] friction
  C_h: 0.05                           # [C] hydrodynamic
  bulk_modulus_pa: 1.66e+9            # [A]
  viscosity_pa_s: 0.028               # [C] ISO VG 32 near 50 C
  density_kg_m3: 870.0                # [C]
  group_speed_unit: rpm               # [C] speed unit inside S and sigma (docs/models.md)
  speed_limit_rpm_ref: 3000.0         # [C] at the reference displacement, scaled as D^(-1/3)
  speed_limit_displacement_ref_l: 0.38
  box_efficiency: 0.98                # [C] two-speed box
accumulator:
  foam_mass_kg: 4.0                   # [C]
  foam_cp_j_kgk: 1500.0               # [C] elastomeric foam, 1.3 - 1.7 kJ/kg/K
  wall_conductance_w_k: 25.0          # [C] hA with foam (slow wall exchange)
  ambient_temperature_k: 300.0        # [C]
  max_pressure_bar: 420.0             # [A] 1st stage limit (2nd stage: 350)
reservoir:
  kind: constant                      # [C] constant | gas
  pressure_bar: 5.0
  gas_volume_l: 150.0
design:                               # hybrid design (Table 1 variables); Table 3 start-#1 optimum
  engine_scale: 0.94
  pm_gear_ratio: 2.12
  pm_displacement_l: 0.38
  acc_gas_volume_min_l: 105.1
  acc_gas_mass_kg: 24.7
  acc_fluid_volume_l: 111.9
