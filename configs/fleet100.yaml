# The paper's example grown to a hundred vessels, generated instead of listed: concentric
# circles of radii 300, 303, ..., 597 m, R_i = radius_i / 300 m so that equal xi puts every
# vessel on one radius (v001, on the innermost circle, is the leader), each starting 30 m
# outside its circle at its path's start point, heading along it, at rest. Everything else
# (plant, current of (1, -1) m/s, gains, 30 % estimate errors, h = 0.1 s, 600 s) comes from
# paper.yaml; `cosim check configs/fleet100.yaml --resolved` lists the hundred vessels.
#
# The graph is a star around v001: with the paper's gains a ring or a line of a hundred couples
# the far ends too weakly to agree within the run (the ring's xi still spread over 1.5 at 600 s);
# a star agrees through v001 in two hops with as few links as the ring (99), so over Zenoh the
# traffic is the ring's. v_L = 0.3 m/s keeps the outermost path at 0.6 m/s. Each link keeps a
# residual disagreement that grows with the control law's sampling period, whatever the
# neighbour-data policy: with the law run at h = 0.1 s |theta|, the sum over the 99 links,
# settles at 0.18; at a control step of 0.02 s (five local updates per exchange; the exchange
# stays at 10 Hz) it settles at 0.037, below the 0.05 of the convergence criterion.
#
#   cosim run configs/fleet100.yaml                      # in process
#   cosim run configs/fleet100.yaml --transport zenoh    # a hundred agent processes
#   python benchmarks/fleet100.py                        # both, timed, with their memory

extends: paper.yaml

name: fleet100
description: >-
  A hundred vessels on concentric circles (radii 300 to 597 m) against the paper's current,
  star graph around the leader.

vessels: null          # the paper's three are replaced by the generated hundred
fleet:
  count: 100           # ids v001 .. v100
  pattern: {type: concentric_circles, radius: 300.0, spacing: 3.0}
  start: {type: offset, lateral: -30.0}   # 30 m to the right of the path: outside a ccw circle

graph: {edges: null, topology: star}

controller: {v_L: 0.3}
time: {control_step: 0.02}

# Over Zenoh a hundred agent processes start on however few cores there are: about a minute on
# two, so they are given five before the run is called off.
transport: {start_timeout: 300.0}
