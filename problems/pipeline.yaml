# The paper's Fig. 1 end to end (task pipeline, docs/reproduction.md): the conventional baseline; stage 1 of the
# design study with the baseline rules (50-point maximin hypercube, SLSQP from the five best feasible points,
# p_max 420 bar); the DP and the benchmark NLP at the stage-1 design (adiabatic, SOC 0.5 -> 0.5); the improved
# rules fitted to that DP; stage 2 with them and p_max 350 bar. Writes results/pipeline/reproduction.md.
name: pipeline
task: pipeline
powertrain: hybrid
cycle: fmtv
model:
  accumulator: thermal
soc:
  initial: 0.5
solver:
  design_study:
    hypercube_points: 50
    starts: 5
