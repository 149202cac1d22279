# Three vessels surveying abreast: identical lawnmower patterns shifted 20 m sideways, so
# that together they sweep lanes 20 m apart. With R_i = 1 for all, equal xi keeps the three
# 20 m apart through the turns as well (the patterns are translates of one another).
#
# A minimal scenario: plant, gains and nominal model are the schema's defaults (the paper's
# section-7 values).
#
# Frame as in the vessel3dof FMU: x north, y east. Legs run north (heading 0); the patterns
# are offset by 20 m in y, and with `turn: left` (the path library's left: towards
# heading + pi/2, here +y) each advances 60 m in y per leg. Together the three sweep lanes
# at y = 0, 20, 40, then 60, 80, 100, and so on.

name: lawnmower3
description: >-
  Three vessels on parallel lawnmower patterns (100 m legs, 60 m apart) offset by 20 m,
  line graph v1 - v2 - v3, light current; 900 s (about the first three legs at 0.4 m/s).

seed: 3

time: {step: 0.1, duration: 900.0}

current: {u_c: 0.2, v_c: -0.1}

# Each vessel starts 10 m short of its pattern's origin, a little off to the side, at rest.
vessels:
  - id: v1
    path: {type: lawnmower, origin: [0.0, 0.0], heading: 0.0, leg_length: 100.0,
           spacing: 60.0, legs: 4, turn: left}
    initial: {x: -10.0, y: 3.0, psi: 0.0}
  - id: v2
    path: {type: lawnmower, origin: [0.0, 20.0], heading: 0.0, leg_length: 100.0,
           spacing: 60.0, legs: 4, turn: left}
    initial: {x: -10.0, y: 23.0, psi: 0.0}
  - id: v3
    path: {type: lawnmower, origin: [0.0, 40.0], heading: 0.0, leg_length: 100.0,
           spacing: 60.0, legs: 4, turn: left}
    initial: {x: -10.0, y: 43.0, psi: 0.0}

graph:
  topology: line
