# The conventional FMTV over the duty cycle (paper §3, §5: 6.27 mpg).
name: conventional
description: Conventional FMTV, stock shift schedule, FMTV duty cycle
task: simulate
vehicle: fmtv
powertrain: conventional
design:
  engine_scale: 1.0
cycle: fmtv
controller: stock
