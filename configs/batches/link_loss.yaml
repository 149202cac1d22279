# Where does cooperation break as messages are lost? The paper's fleet (3 vessels, line
# graph, 1.41 m/s current) and the 8-vessel ring (configs/ring8.yaml), 300 s each, with
# independent (Bernoulli) loss of 0 to 90 % on every directed edge. The base scenarios have
# no `links:` section: `set` gives every case one (the loss model must be named before a
# dotted key can set its probability), and the axis then sets `p`. At h = 0.1 s each edge
# sends 10 messages a second (hold, predict; event fewer); the results table gives per edge
# `link.A->B.sent`, `.delivered`, `.mean_age` (ticks) and `.bytes_per_s`, and over the edges
# `link_sent_rate` and `link_delivered_rate` (messages per second per edge), beside the
# usual metrics.
#
# Each case under each neighbour-data policy (controller.neighbour_data): hold, predict, and
# event-triggered sending (threshold 0.01, heartbeat 2 s: controller.event).
#
#   cosim batch configs/batches/link_loss.yaml --workers 2      # 60 cases
#   cosim batch configs/batches/link_loss.yaml --cases 0,59 --set time.duration=20

name: link-loss
description: Paper's fleet and the 8-vessel ring under 0 to 90 % Bernoulli loss on every edge, hold vs predict vs event.

set:
  time.duration: 300.0
  links: {default: {loss: {model: bernoulli, p: 0.0}}}

sweep:
  grid:
    base: [../paper.yaml, ../ring8.yaml]
    links.default.loss.p: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    controller.neighbour_data: [hold, predict, event]

output: "runs/batches/{name}"
workers: null
