# A baseline without cooperation: the paper's fleet, paths and start, each vessel steered alone
# by integral line-of-sight guidance with PID surge and heading control (controller type
# `los`). Nothing crosses the graph, so nothing holds the vessels on one radius: compare its
# formation spread with the paper's law on the same water,
#
#   cosim run configs/los_baseline.yaml
#   cosim run configs/paper.yaml --set current.speed=0.2 --set current.direction_deg=-45
#
# The current is milder than the paper's 1.41 m/s: LOS neither knows nor estimates it, and
# against a current stronger than its own speed no path follower of this kind makes headway.

extends: paper.yaml
name: los-baseline
description: >-
  The paper's three vessels on their concentric circles, each following its own path by
  integral LOS guidance and PID control, with no communication: the formation drifts apart.

current:
  speed: 0.2
  direction_deg: -45.0

controller:
  type: los
  u_d: 0.4                         # desired surge speed of the 30 m path; vessel i gets R_i u_d
  delta: 4.0                       # lookahead distance, m
  k_s: 0.5                         # gain of the virtual target along the path, 1/s
  sigma_y: 0.35                    # integral LOS gain (0: plain LOS)
  kp_u: 400.0                      # surge PID: N s/m, N/m, N s^2/m
  ki_u: 40.0
  kd_u: 0.0
  kp_psi: 300.0                    # heading PID: N m/rad, N m/(rad s), N m s/rad
  ki_psi: 20.0
  kd_psi: 910.0
  tau_u_max: 200.0                 # saturation of surge force, N
  tau_r_max: 200.0                 # saturation of yaw moment, N m
