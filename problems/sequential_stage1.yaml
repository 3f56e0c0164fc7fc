# Stage 1 of the paper's sequential method (§7, Table 3): a maximin Latin hypercube of 50 points over the Table 1
# design space, every point simulated with the baseline rules over the duty cycle and checked against the Table 2
# constraints (0-45 mph within 24 s, 55 mph on 2 %, 45 mph on 3 %, engine only, accumulator empty), then SLSQP from
# the five best feasible points; p_max 420 bar (the vehicle file's). docs/sequential.md.
name: sequential_stage1
task: sequential_design
powertrain: hybrid
controller: baseline_rules
cycle: fmtv
model:
  accumulator: thermal
soc:
  initial: 0.5
solver:
  hypercube_points: 50
  starts: 5
