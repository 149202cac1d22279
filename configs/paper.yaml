# The illustrative example of the paper (section 7), stated in full.
#
# Every value below is also the schema's default, but this file says each one explicitly so
# that it reads as the paper's example line by line (docs/cpf-law.md, "The paper's example").
# Units are SI throughout; angles in rad.
#
#   cosim check configs/paper.yaml

name: paper-section7
description: >-
  Three identical surface vessels follow concentric circles (radii 30, 40, 50 m) around the
  origin against a 1.41 m/s current, cooperating over the line graph v1 - v2 - v3 so that
  they end up on one radius.

# The paper gives no seed: its only random element is the sign of each 30 % estimate error.
seed: 2007

# h = 0.1 s macro step. The paper does not give the run length; everything of interest
# (paths reached, vessels on one radius, estimates converged) happens within 600 s.
time:
  step: 0.1
  duration: 600.0

# nu_c = (1, -1, 0) m/s in the inertial frame, stronger than the path speeds (0.4 to
# 0.67 m/s), so the vessels must fight it. Only the plants see it; the controllers estimate it.
current:
  u_c: 1.0
  v_c: -1.0

# "n = 3 identical vehicles": one plant description shared by every vessel.
fleet_defaults:
  fmu:
    path: builtin:vessel3dof       # the project's own 3-DOF model of eq. 5, built on demand
    fmi_version: 2
    interface: me                  # model exchange: the project integrates it ...
    solver: {method: rk4, substeps: 1, rtol: 1.0e-8}   # ... with fixed-step RK4 over each h
    port_map:                      # the FMU already uses the canonical port names
      inputs: {tau_u: tau_u, tau_v: tau_v, tau_r: tau_r}
      outputs: {x: x, y: y, psi: psi, u_r: u_r, v_r: v_r, r: r}
    parameters:                    # the true physical parameters of section 7
      m_u: 421.8                   # kg
      m_v: 1008.1                  # kg
      I_r: 690.5                   # kg m^2
      X_u: -0.5                    # kg/s
      X_uu: -23.1                  # X_|u|u, kg/m
      Y_uv: -926.0                 # kg/m
      Y_ur: 227.6                  # kg
      N_r: -0.26                   # kg m^2/s
      N_rr: -1764.2                # N_|r|r, kg m^2
    current_parameters: {u_c: u_c, v_c: v_c}   # the FMU takes `current` through these
  initial_estimates: null          # drawn: 30 % off the truth, see controller.initial_estimates

# Paths: circles centred at the origin, travelled counter-clockwise, gamma the arc length:
# eta_d = (rho cos(gamma/rho), rho sin(gamma/rho), gamma/rho + pi/2).
# "Matrix C equals 1/3 diag(3, 4, 5)" is the reparameterisation R = diag(1, 4/3, 5/3) with
# xi_i = gamma_i / R_i: vessel 1 (30 m) is the leader, and equal xi puts all three on one
# radius (a 40 m circle is 4/3 as long as a 30 m one).
# Initial state of vessel i (1-based): (x, y, psi) = (50 + 10 i, 10 (i - 1), pi/2), nu_r = 0.
# Not stated in the paper, and the natural choice: gamma_i(0) = 0 and gamma_dot_i(0) = R_i v_L
# (gamma_dot: null means exactly that).
vessels:
  - id: v1
    path: {type: circle, radius: 30.0, center: [0.0, 0.0], direction: ccw, start_angle: 0.0}
    R: 1.0
    initial: {x: 60.0, y: 0.0, psi: 1.5707963267948966, u_r: 0.0, v_r: 0.0, r: 0.0}
    initial_controller: {gamma: 0.0, gamma_dot: null}
  - id: v2
    path: {type: circle, radius: 40.0, center: [0.0, 0.0], direction: ccw, start_angle: 0.0}
    R: 1.3333333333333333          # 4/3
    initial: {x: 70.0, y: 10.0, psi: 1.5707963267948966, u_r: 0.0, v_r: 0.0, r: 0.0}
    initial_controller: {gamma: 0.0, gamma_dot: null}
  - id: v3
    path: {type: circle, radius: 50.0, center: [0.0, 0.0], direction: ccw, start_angle: 0.0}
    R: 1.6666666666666667          # 5/3
    initial: {x: 80.0, y: 20.0, psi: 1.5707963267948966, u_r: 0.0, v_r: 0.0, r: 0.0}
    initial_controller: {gamma: 0.0, gamma_dot: null}

# Adjacency [[0,1,0],[1,0,1],[0,1,0]]: v2 talks to v1 and v3, which do not talk to each other.
graph:
  edges: [[v1, v2], [v2, v3]]

controller:
  type: cpf
  v_L: 0.4                         # reference speed of the leader's path parameter, m/s
  gains:
    K1: 0.0375                     # K1 = 0.0375 I3 (path-following, step 1)
    K2: 200.0                      # K2 = 200 I3 (path-following, step 2)
    Sigma: [1.0e-3, 1.0e-3, 0.0]   # current adaptation; 0 for the (absent) yaw component
    Gamma: [50.0, 100.0, 100.0, 100.0]   # adaptation of (X_|u|u, Y_uv, Y_ur, N_|r|r)
    E: 0.1                         # E = 0.1 I3: the same e_i for every vessel
    B: 1.0                         # B = I3
    D: 0.01                        # D = 0.01 I3
  # What the controllers know: M = diag(m_u, m_v, I_r) and phi_k = (X_u, N_r).
  model: {m_u: 421.8, m_v: 1008.1, I_r: 690.5, X_u: -0.5, N_r: -0.26}
  # "initialised with a 30% error (each vehicle has an independent initialization)": every
  # component of nu_c_hat(0) and phi_hat(0) starts 30 % above or below its true value (the
  # plant's current and its parameters X_uu, Y_uv, Y_ur, N_rr, which the controllers never
  # see), the sign drawn per vessel and component from the seed.
  initial_estimates: {relative_error: 0.3}

# One process, agents exchanging messages in memory (bit-identical to Zenoh).
transport:
  kind: inprocess
  deadline: 10.0                   # s: an agent silent this long over one tick is named
  start_timeout: 60.0              # s: for every agent to come up (runs across machines)
  zenoh: {prefix: cosim, mode: peer, listen: [], connect: [], multicast_scouting: false}

log:
  path: "runs/{name}-{run_id}.mcap"
  flush_every: 10                  # steps per chunk: a killed run keeps every step up to its last flush
  figures: true                    # trajectories (Fig. 2) and errors (Fig. 3) next to the log
