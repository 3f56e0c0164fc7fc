# problems/dp_benchmark.yaml with the engine map convex in torque (engine.map_fit: convex,
# docs/models.md §2): the same problem for the DP and the NLP on that engine model (docs/benchmark.md,
# "On the convex engine map"). Only the name and the vehicle override differ from the data-map file.
name: dp_benchmark_convex
vehicle_overrides:
  engine.map_fit: convex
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
