# The benchmark NLP of problems/nlp_benchmark_collocation.yaml with faster settings (docs/collocation.md, "The faster
# settings"): no clutch search and no solve with the gears relaxed before the rounding; the local window search
# alone. On the FMTV duty cycle these settings take 44 min and end +0.42 % above the finest DP (those of
# nlp_benchmark_collocation.yaml: about 1.5 h, +0.40 %), but on the whole NYCC cycle +0.90 % (against +0.47 %). Use it for
# quick runs, not where the answer must be within 0.5 % on any cycle. No stored result (over 10 min).
name: nlp_benchmark_fast
task: benchmark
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
  method: collocation   # relaxed gears and clutch, continuation, rounding, searches (docs/collocation.md)
  transcription: trapezoidal   # the DP's step rule; hermite_simpson for a 4th-order rule
  terminal: penalty
  alpha_kg: 50
  # the full cycle converges slowly (docs/collocation.md): stop each solve at IPOPT's acceptable level once the
  # objective changes by less than 1e-7 (relative) over 15 iterations, and allow 5000 iterations
  acceptable_tol: 1.0e-2
  acceptable_obj_change_tol: 1.0e-7
  max_iter: 5000
  # the clutch continuation as in nlp_benchmark_collocation.yaml (it converges to eps = 0.1 on the duty cycle)
  clutch_smoothing: [0.3, 0.1]
  # the gears picked at the continuation's PM torque, without the solve with the clutch rounded and the gears
  # still relaxed in between
  rounding_gear_solve: false
  # no clutch search: the window search alone, 30-interval windows re-chosen at the costate prices with the
  # window's SOC use held, each re-solved as its own NLP with 30 intervals either side and capped at 1000
  # iterations; it stops when no untried window is priced as paying
  clutch_search_passes: 0
  clutch_search_max_iter: 1000
  window_search_passes: 300
  window_search_length: 30
  window_search_margin: 30
