"""Ticks per second with link models on and off, in process and over Zenoh, side by side.

The paper's scenario (configs/paper.yaml, 3 vessels on the line graph), each run a full
co-simulation (FMU plants, CPF law, MCAP log) of `--ticks` ticks, timed from the first to the
last logged tick. Three link settings, each timed in the same run as the others:

* off: no `links:` section (every edge delivers every message at its tick),
* bernoulli: 30 % Bernoulli loss on every directed edge,
* mix: bursty Gilbert-Elliott loss on every edge (p_good_to_bad 0.1, p_bad_to_good 0.25: a
  mean loss of 29 % in bursts of 4 ticks on average), delayed 2 + U{0..3} ticks, and the edge
  v3->v2 sending only every 5th tick;

and event-triggered sending (`controller.neighbour_data: event`, threshold 0.01, heartbeat 2 s):

* event: no `links:` section (the run gets ideal link models, for the ages),
* event+bernoulli: with the 30 % Bernoulli loss above.

Over Zenoh (`--transport zenoh` as `cosim run` does it: TLS with throw-away keys, the
orchestrator a router with the run's access control, one agent process per vessel) and in
process. The settings alternate within each round (off, bernoulli, mix, event,
event+bernoulli, then the next round in reverse order), and the best of `--rounds` rounds is
printed, with the ratio to "off", the messages sent per second per edge and the share of them
the links delivered.

    python benchmarks/links.py [--ticks 2000] [--rounds 2] [--transport both|inprocess|zenoh]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cosim.config.loading import load_scenario
from cosim.locations import CONFIGS
from cosim.run import run_scenario

from process_cpu import TickMeter

CONFIG = CONFIGS / "paper.yaml"
BERNOULLI = {"default": {"loss": {"model": "bernoulli", "p": 0.3}}}
EVENT = "controller.neighbour_data=event"
# name: (links section or None, further overrides)
CASES: dict[str, tuple[dict | None, tuple[str, ...]]] = {
    "off": (None, ()),
    "bernoulli": (BERNOULLI, ()),
    "mix": ({
        "default": {
            "loss": {"model": "gilbert_elliott", "p_good_to_bad": 0.1, "p_bad_to_good": 0.25,
                     "loss_good": 0.0, "loss_bad": 1.0},
            "delay": {"ticks": 2, "jitter_ticks": 3},
        },
        "edges": {"v3->v2": {"period": 5}},
    }, ()),
    "event": (None, (EVENT,)),
    "event+bernoulli": (BERNOULLI, (EVENT,)),
}


def timed_run(
    kind: str, links: dict | None, extra: tuple[str, ...], ticks: int, folder: Path, label: str
) -> tuple[TickMeter, float | None, float | None]:
    """(rate and CPU per tick of one run, messages sent per second per edge and the share of
    them the links delivered; None, None without link models, which send and deliver all)."""
    probe = load_scenario(CONFIG)
    overrides = [f"time.duration={(ticks - 1) * probe.time.step}", f"transport.kind={kind}", "log.figures=false"]
    if links is not None:
        overrides.append(f"links={json.dumps(links)}")
    scenario = load_scenario(CONFIG, [*overrides, *extra])
    meter = TickMeter(last_tick=scenario.steps)
    result = run_scenario(scenario, log_path=folder / f"{label}.mcap", on_step=meter, figures=False)
    if "link_sent_rate" not in result.metrics:
        return meter, None, None
    rate, delivered = result.metrics["link_sent_rate"], result.metrics["link_delivered_rate"]
    return meter, rate, delivered / rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--transport", choices=("both", "inprocess", "zenoh"), default="both")
    args = parser.parse_args()
    kinds = {"both": ("inprocess", "zenoh"), "inprocess": ("inprocess",), "zenoh": ("zenoh",)}[args.transport]
    print(f"{CONFIG.name}: {args.ticks} ticks per run, best of {args.rounds} rounds, {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as folder:
        for kind in kinds:
            best: dict[str, TickMeter] = {}
            traffic: dict[str, tuple[float | None, float | None]] = {}
            for round_ in range(args.rounds):
                names = list(CASES) if round_ % 2 == 0 else list(reversed(CASES))
                for name in names:
                    links, extra = CASES[name]
                    meter, rate, share = timed_run(kind, links, extra, args.ticks, Path(folder), f"{kind}-{name}-{round_}")
                    traffic[name] = (rate, share)
                    if name not in best or meter.rate() > best[name].rate():
                        best[name] = meter
            off = best["off"]
            label = "in process" if kind == "inprocess" else "Zenoh (TLS + ACL)"
            for name, meter in best.items():
                rate, share = traffic[name]
                sent = "a message per tick and edge, all delivered (no link model)" if rate is None else \
                    f"{rate:5.2f} msg/s per edge sent, {share:.1%} of them delivered"
                print(
                    f"{label:18s} {name:15s} {meter.rate():7.0f} ticks/s, ratio to off {meter.rate() / off.rate():6.1%}; "
                    f"CPU per tick {1e6 * meter.cpu_per_tick():6.0f} us; cores busy {meter.cores_busy():.2f}; {sent}"
                )


if __name__ == "__main__":
    main()
