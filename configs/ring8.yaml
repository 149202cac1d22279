# Eight vessels abreast on parallel straight lines 10 m apart, heading east, cooperating over
# a ring. With R_i = 1 for all, equal xi means equal distance along the lines: the
# cooperation law must bring the staggered starts into one line abreast.
#
# A minimal scenario: plant, gains and nominal model are the schema's defaults (the paper's
# section-7 values).
#
# Frame as in the vessel3dof FMU: x north, y east, psi from north towards east, so
# "heading east" is psi = pi/2 and the lines are spaced 10 m apart in x.

name: ring8
description: >-
  Eight vessels on parallel eastbound lines 10 m apart, ring graph, moderate current
  (0.3, -0.2) m/s, starting staggered along their lines; 300 s.

seed: 8

time: {step: 0.1, duration: 300.0}

# A moderate current, weaker than the path speed (0.4 m/s) so it is a disturbance rather
# than the dominant force.
current: {u_c: 0.3, v_c: -0.2}

# Line k (k = 0..7) starts at x = 10 k. Vessel k starts 4 m to the north of its line and
# 5 k m behind its start, heading east at rest: the fleet is staggered along the lines.
vessels:
  - {id: v1, path: {type: line, start: [0.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 4.0, y: 0.0, psi: 1.5707963267948966}}
  - {id: v2, path: {type: line, start: [10.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 14.0, y: -5.0, psi: 1.5707963267948966}}
  - {id: v3, path: {type: line, start: [20.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 24.0, y: -10.0, psi: 1.5707963267948966}}
  - {id: v4, path: {type: line, start: [30.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 34.0, y: -15.0, psi: 1.5707963267948966}}
  - {id: v5, path: {type: line, start: [40.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 44.0, y: -20.0, psi: 1.5707963267948966}}
  - {id: v6, path: {type: line, start: [50.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 54.0, y: -25.0, psi: 1.5707963267948966}}
  - {id: v7, path: {type: line, start: [60.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 64.0, y: -30.0, psi: 1.5707963267948966}}
  - {id: v8, path: {type: line, start: [70.0, 0.0], heading: 1.5707963267948966},
     initial: {x: 74.0, y: -35.0, psi: 1.5707963267948966}}

# v1 - v2 - ... - v8 - v1: every vessel hears two neighbours.
graph:
  topology: ring
