# Bursty loss at a fixed mean: a Gilbert-Elliott chain on every directed edge (starting good,
# moving every tick; the good state delivers everything, the bad state nothing). With
# p_good_to_bad = p_bad_to_good = p the chain spends half its ticks bad (mean loss 50 %) in
# bursts of 1/p ticks on average: 1 tick (p = 1: good and bad alternate), 2, 5, 10, 20 and 50
# ticks (5 s at h = 0.1 s). Same mean loss, longer silences. Paper's fleet and the 8-vessel
# ring, 300 s each.
#
# Each case under each neighbour-data policy (controller.neighbour_data): hold, predict, and
# event-triggered sending (threshold 0.01, heartbeat 2 s: controller.event).
#
#   cosim batch configs/batches/link_burst.yaml --workers 2     # 36 cases
#   cosim batch configs/batches/link_burst.yaml --cases 0,35 --set time.duration=20

name: link-burst
description: Paper's fleet and the 8-vessel ring under 50 % Gilbert-Elliott loss in bursts of 1 to 50 ticks, hold vs predict vs event.

set:
  time.duration: 300.0
  links:
    default:
      loss: {model: gilbert_elliott, p_good_to_bad: 1.0, p_bad_to_good: 1.0, loss_good: 0.0, loss_bad: 1.0}

sweep:
  grid:
    base: [../paper.yaml, ../ring8.yaml]
    controller.neighbour_data: [hold, predict, event]
  zip:                              # mean burst 1/p_bad_to_good = 1, 2, 5, 10, 20, 50 ticks
    links.default.loss.p_bad_to_good: [1.0, 0.5, 0.2, 0.1, 0.05, 0.02]
    links.default.loss.p_good_to_bad: [1.0, 0.5, 0.2, 0.1, 0.05, 0.02]

output: "runs/batches/{name}"
workers: null
