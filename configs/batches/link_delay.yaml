# Late messages: every directed edge delivers every message, `ticks` + U{0..jitter_ticks}
# ticks after it was sent: a fixed part of 0 to 4 s and a jitter of none or up to 1 s, so the
# longest delay is 50 ticks = 5 s at h = 0.1 s. The receiver uses the newest message it holds
# (a jittered link can deliver out of order) and the CPF law carries the held xi_j by the
# vessel's own progress over its age. Paper's fleet and the 8-vessel ring, 300 s each.
#
# Each case under each neighbour-data policy (controller.neighbour_data): hold, predict, and
# event-triggered sending (threshold 0.01, heartbeat 2 s: controller.event).
#
#   cosim batch configs/batches/link_delay.yaml --workers 2     # 72 cases
#   cosim batch configs/batches/link_delay.yaml --cases 0,71 --set time.duration=20

name: link-delay
description: Paper's fleet and the 8-vessel ring with 0 to 4 s of delay plus 0 or 1 s of jitter on every edge, hold vs predict vs event.

set:
  time.duration: 300.0
  links: {default: {delay: {ticks: 0, jitter_ticks: 0}}}

sweep:
  grid:
    base: [../paper.yaml, ../ring8.yaml]
    links.default.delay.ticks: [0, 5, 10, 20, 30, 40]
    links.default.delay.jitter_ticks: [0, 10]
    controller.neighbour_data: [hold, predict, event]

output: "runs/batches/{name}"
workers: null
