# Fleet size x communication graph. A sweep changes the fleet through its `base` axis: each
# value is a scenario file (relative to this file) with its own vessel list, here 3, 5 and
# 8 vessels; graph.topology then names the graph over that fleet in its listed order
# (star: the first vessel is the hub). The results table's `vessels` column gives each
# case's fleet size.
#
# The bases differ in size alone (all three follow the paper's concentric circles, one
# vessel per 10 m of radius), and everything else that matters is set to one value for every
# case: the current, the run length and the graph (`graph.edges: null` drops paper.yaml's
# explicit edges so that the topology axis applies).
#
#   cosim batch configs/batches/fleet_topology.yaml             # 12 cases
#   cosim batch configs/batches/fleet_topology.yaml --cases 0,11 --set time.duration=20

name: fleet-topology
description: Fleets of 3, 5 and 8 vessels over line, ring, star and complete graphs.

set:
  time.duration: 400.0
  current.u_c: 0.5              # m/s, a moderate current common to every fleet
  current.v_c: -0.5
  graph.edges: null

sweep:
  grid:
    base: [../paper.yaml, ../line5.yaml, ../circles8.yaml]
    graph.topology: [line, ring, star, complete]

output: "runs/batches/{name}"
workers: null
