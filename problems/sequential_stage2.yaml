# Stage 2 of the paper's sequential method (§9, Table 4): the stage-1 study again, with the improved rules fitted
# to the DP benchmark (hhv-nlp extract-rules, results/extracted_rules/) and the pressure limit lowered to 350 bar;
# a maximin Latin hypercube of 50 points, then SLSQP from the five best feasible points. docs/sequential.md.
name: sequential_stage2
task: sequential_design
powertrain: hybrid
vehicle_overrides:
  accumulator.max_pressure_bar: 350
controller: improved_rules
rules: ../results/extracted_rules/dp_benchmark_rules.yaml
cycle: fmtv
model:
  accumulator: thermal
soc:
  initial: 0.5
solver:
  hypercube_points: 50
  starts: 5
