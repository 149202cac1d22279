# A mixed fleet: two of the paper's 420 kg vessels (the project's C FMU) and two Otter USVs
# (Fossen's published 3-DOF parameters, a pythonfmu FMU in NED with the heading in degrees and
# position-only outputs), in one formation on concentric circles, all under the paper's law.
#
# Each Otter's controller gets its own nominal model, deliberately the diagonal one the law
# assumes (M = diag(m_u, m_v, I_r), known X_u and N_r): the Otter's M couples sway and yaw
# (M23 = 12.25 kg m) and its sway damping is linear (Y_v = -162.5 kg/s), neither of which the
# law's regressor can represent. So the cooperation runs with model mismatch on half the fleet.
#
#   cosim run configs/mixed_fleet.yaml

name: mixed-fleet
description: >-
  Two paper vessels and two Otter USVs on concentric circles (radii 30, 40, 50, 60 m) in a
  0.3 m/s current, over the line graph v1 - o1 - v2 - o2; the Otters' controllers know only a
  diagonal nominal model of their hull.

seed: 2007
time: {step: 0.1, duration: 600.0}

current:
  speed: 0.3
  direction_deg: -45.0

# Every vessel defaults to the paper's: the project's C FMU of eq. 5 (its parameters are the
# paper's section 7 values) integrated by RK4, and the paper's controller.
fleet_defaults:
  fmu: {path: builtin:vessel3dof, fmi_version: 2, interface: me}

controller:
  type: cpf
  v_L: 0.4
  gains: {K1: 0.0375, K2: 200.0, Sigma: [1.0e-3, 1.0e-3, 0.0], Gamma: [50.0, 100.0, 100.0, 100.0],
          E: 0.1, B: 1.0, D: 0.01}
  initial_estimates: {relative_error: 0.3}

vessels:
  - id: v1
    path: {type: circle, radius: 30.0}
    R: 1.0
    initial: {x: 60.0, y: 0.0, psi: 1.5707963267948966}
  - id: o1
    path: {type: circle, radius: 40.0}
    R: 1.3333333333333333
    initial: {x: 70.0, y: 10.0, psi: 1.5707963267948966}
    fmu: &otter
      path: builtin:otter
      fmi_version: 2
      interface: cs                  # pythonfmu: co-simulation, its own RK4 (max_step 0.01 s)
      port_map:
        frame: ned                   # x north, y east, heading clockwise from north, sway to starboard
        angle_unit: deg
        input_frame: body
        inputs: {tau_u: X_cmd, tau_v: Y_cmd, tau_r: N_cmd}
        outputs: {x: north, y: east, psi: heading_deg, u_r: null, v_r: null, r: null}
        velocity_estimator:
          type: kalman
          process_noise: {position: 1.0, heading: 0.1}
          measurement_noise: {position: 0.01, heading: 0.001}
        subtract_current: true       # the law wants water-relative velocities (README: FMUs)
      parameters: {}                 # Fossen's values are the FMU's defaults
      current_parameters: {u_c: current_north, v_c: current_east}
      start_values: {x: north0, y: east0, psi: heading0_deg}   # it takes its start pose as parameters
      start_check: error
    # The Otter names none of X_uu, Y_uv, Y_ur, N_rr, so estimates cannot be drawn off its truth:
    # they start at zero (and V3, V_c and the estimate errors are not a number).
    initial_estimates: {nu_c_hat: [0.0, 0.0], phi_hat: [0.0, 0.0, 0.0, 0.0]}
    controller: &otter_controller
      model: {m_u: 85.5, m_v: 162.5, I_r: 42.65, X_u: -77.55, N_r: -42.65}
      gains: {K2: [300.0, 600.0, 600.0]}  # high gain: what the law does not model, it must overpower
  - id: v2
    path: {type: circle, radius: 50.0}
    R: 1.6666666666666667
    initial: {x: 80.0, y: 20.0, psi: 1.5707963267948966}
  - id: o2
    path: {type: circle, radius: 60.0}
    R: 2.0
    initial: {x: 90.0, y: 30.0, psi: 1.5707963267948966}
    fmu: *otter
    initial_estimates: {nu_c_hat: [0.0, 0.0], phi_hat: [0.0, 0.0, 0.0, 0.0]}
    controller: *otter_controller

graph:
  edges: [[v1, o1], [o1, v2], [v2, o2]]
