# Event-triggered sending (controller.neighbour_data: event): each vessel sends (xi, xi_dot)
# only when its xi departs from what its neighbours extrapolate from its last message by more
# than `threshold` (units of xi, m of the leader's path), and at the latest every `heartbeat`
# seconds. The threshold from 0 (send on any departure) to 1 (20 times the |theta| tolerance
# of "converged": in effect heartbeats only), heartbeats of 2 and 10 s, on perfect links and
# with 50 % Bernoulli loss. Paper's fleet and the 8-vessel ring, 300 s each.
#
#   cosim batch configs/batches/link_event.yaml --workers 2     # 56 cases
#   cosim batch configs/batches/link_event.yaml --cases 0,55 --set time.duration=20

name: link-event
description: Event-triggered sending on the paper's fleet and the 8-vessel ring, threshold 0 to 1, heartbeat 2 or 10 s, 0 or 50 % loss.

set:
  time.duration: 300.0
  controller.neighbour_data: event
  links: {default: {loss: {model: bernoulli, p: 0.0}}}

sweep:
  grid:
    base: [../paper.yaml, ../ring8.yaml]
    controller.event.threshold: [0.0, 0.001, 0.003, 0.01, 0.03, 0.1, 1.0]
    controller.event.heartbeat: [2.0, 10.0]
    links.default.loss.p: [0.0, 0.5]

output: "runs/batches/{name}"
workers: null
