# How the cooperation gains of section 6 shape the paper's example:
#   gamma_ddot_i = -d_i mu_i - b_i zeta_i - (e_i / R_i) sum_j (xi_i - xi_j)
# E couples neighbours' path parameters (consensus), B damps the speed error zeta, D feeds
# the path-following error back into the path parameter's motion. The paper uses E = 0.1,
# B = 1, D = 0.01 (each times I3). Twenty seeded draws, log-uniform over two decades around
# each: the same draws every time, and per-axis streams so dropping an axis keeps the rest.
#
#   cosim batch configs/batches/cooperation_gains.yaml
#   cosim batch configs/batches/cooperation_gains.yaml --cases 0:2 --set time.duration=20

name: cooperation-gains
description: Paper's example with E, B and D drawn log-uniformly around the paper's values.

base: ../paper.yaml

set:
  time.duration: 600.0

sweep:
  random:
    count: 20
    seed: 6
    axes:
      controller.gains.E: {loguniform: [0.01, 1.0]}
      controller.gains.B: {loguniform: [0.1, 10.0]}
      controller.gains.D: {loguniform: [0.001, 0.1]}

output: "runs/batches/{name}"
workers: null
