# The paper's pattern grown to eight vessels: concentric circles of radii 30 to 100 m, each
# vessel starting as the paper's vessel i would ((x, y, psi) = (50 + 10 i, 10 (i - 1), pi/2)),
# R_i = radius_i / 30 m so that equal xi puts every vessel on one radius (the leader is v1).
# With paper.yaml (3) and line5.yaml (5) it makes the fleet-size axis of
# batches/fleet_topology.yaml a sweep over size alone. Everything else comes from paper.yaml.

extends: paper.yaml

name: circles8
description: >-
  Eight vessels on concentric circles (radii 30 to 100 m) against the paper's current, ring
  graph.

vessels:
  - id: v1
    path: {type: circle, radius: 30.0}
    R: 1.0
    initial: {x: 60.0, y: 0.0, psi: 1.5707963267948966}
  - id: v2
    path: {type: circle, radius: 40.0}
    R: 1.3333333333333333
    initial: {x: 70.0, y: 10.0, psi: 1.5707963267948966}
  - id: v3
    path: {type: circle, radius: 50.0}
    R: 1.6666666666666667
    initial: {x: 80.0, y: 20.0, psi: 1.5707963267948966}
  - id: v4
    path: {type: circle, radius: 60.0}
    R: 2.0
    initial: {x: 90.0, y: 30.0, psi: 1.5707963267948966}
  - id: v5
    path: {type: circle, radius: 70.0}
    R: 2.3333333333333335
    initial: {x: 100.0, y: 40.0, psi: 1.5707963267948966}
  - id: v6
    path: {type: circle, radius: 80.0}
    R: 2.6666666666666665
    initial: {x: 110.0, y: 50.0, psi: 1.5707963267948966}
  - id: v7
    path: {type: circle, radius: 90.0}
    R: 3.0
    initial: {x: 120.0, y: 60.0, psi: 1.5707963267948966}
  - id: v8
    path: {type: circle, radius: 100.0}
    R: 3.3333333333333335
    initial: {x: 130.0, y: 70.0, psi: 1.5707963267948966}

# A ring: every vessel hears two others, and v8 closes the loop back to the leader.
graph:
  edges: null
  topology: ring
