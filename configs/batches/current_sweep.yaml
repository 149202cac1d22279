# Where does cooperation break as the current grows? The paper's example (three vessels on
# concentric circles, line graph) against currents of 0.25 to 2.5 m/s from four directions;
# the paper's own current, (1, -1) m/s, is about 1.41 m/s at -45 degrees, and the path
# speeds are 0.4 to 0.67 m/s, so most of this range is stronger than the vessels' pace.
#
#   cosim batch configs/batches/current_sweep.yaml              # 24 cases, every core
#   cosim batch configs/batches/current_sweep.yaml --cases 0:2 --set time.duration=20
#
# The plots include heat maps of speed x direction (final errors, convergence time, effort).

name: current-sweep
description: Paper's example (section 7) under currents of 0.25 to 2.5 m/s from four directions.

base: ../paper.yaml

set:
  time.duration: 600.0          # the paper's example settles within 600 s at its own current

sweep:
  grid:
    current.speed: [0.25, 0.5, 1.0, 1.5, 2.0, 2.5]         # m/s (0 would be one case four times)
    current.direction_deg: [-135.0, -45.0, 45.0, 135.0]    # degrees

output: "runs/batches/{name}"
workers: null                   # every core of this machine
