# The paper's example grown to five vessels: concentric circles of radii 30, 40, 50, 60 and
# 70 m, cooperating over a line graph v1 - v2 - v3 - v4 - v5.
#
# Everything not stated here (plant, current, gains, h, 600 s, 30 % estimate errors drawn
# from the seed) comes from paper.yaml. Lists replace, so `vessels` is the full new fleet.

extends: paper.yaml

name: line5
description: >-
  Five vessels on concentric circles (radii 30 to 70 m) against the paper's current, line
  graph; R_i = radius_i / 30 so that equal xi puts every vessel on one radius.

# Each vessel starts as the paper's vessel i would, continuing its pattern
# (x, y, psi) = (50 + 10 i, 10 (i - 1), pi/2); R_i = radius / 30 m (the leader is v1).
vessels:
  - id: v1
    path: {type: circle, radius: 30.0}
    R: 1.0
    initial: {x: 60.0, y: 0.0, psi: 1.5707963267948966}
  - id: v2
    path: {type: circle, radius: 40.0}
    R: 1.3333333333333333          # 4/3
    initial: {x: 70.0, y: 10.0, psi: 1.5707963267948966}
  - id: v3
    path: {type: circle, radius: 50.0}
    R: 1.6666666666666667          # 5/3
    initial: {x: 80.0, y: 20.0, psi: 1.5707963267948966}
  - id: v4
    path: {type: circle, radius: 60.0}
    R: 2.0
    initial: {x: 90.0, y: 30.0, psi: 1.5707963267948966}
  - id: v5
    path: {type: circle, radius: 70.0}
    R: 2.3333333333333335          # 7/3
    initial: {x: 100.0, y: 40.0, psi: 1.5707963267948966}

# paper.yaml lists its edges; a named topology replaces them (edges: null removes the
# inherited key, since a graph gives exactly one of the two).
graph:
  edges: null
  topology: line
