"""What the live view costs: the paper's run (600 s, 6001 ticks, in process, no figures) with
`--live` off and on, on, with a Foxglove WebSocket client on 127.0.0.1 subscribed to every
channel and reading everything the server sends. The client is a process of its own, as the
Foxglove app is (in this process it would compete for the interpreter's lock). Runs
alternate, best of five each.

Goal: live on at most 10 % slower than off.

    python benchmarks/live_view.py [--runs 5] [--no-client]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import websockets

from cosim.config.loading import load_scenario
from cosim.local_agents import free_loopback_ports
from cosim.locations import CONFIGS
from cosim.run import run_scenario


async def follow(port: int, timeout: float) -> int:
    """Subscribe to every channel the server advertises and count what arrives, until the
    server goes away (the run's end) or `timeout`."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
            break
        except OSError:
            if time.monotonic() > deadline:
                return 0
            await asyncio.sleep(0.005)
    received = subscribed = 0
    try:
        async with socket:
            while time.monotonic() < deadline:
                data = await asyncio.wait_for(socket.recv(), timeout=max(deadline - time.monotonic(), 0.01))
                if isinstance(data, bytes):
                    received += 1
                    continue
                message = json.loads(data)
                if message["op"] == "advertise":
                    wanted = [{"id": subscribed + k + 1, "channelId": c["id"]} for k, c in enumerate(message["channels"])]
                    subscribed += len(wanted)
                    await socket.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
    except (websockets.ConnectionClosed, TimeoutError):
        pass
    return received


def one_run(folder: Path, name: str, live: bool, client: bool) -> tuple[float, int]:
    scenario = load_scenario(CONFIGS / "paper.yaml", ["log.figures=false"])
    address = None
    follower = None
    if live:
        (port,) = free_loopback_ports(1)
        address = ("127.0.0.1", port)
        if client:
            follower = subprocess.Popen([sys.executable, __file__, "--follow", str(port)], stdout=subprocess.PIPE, text=True)
            time.sleep(0.5)  # its start-up, before the server is there to connect to
    result = run_scenario(scenario, run_id=name, log_path=folder / f"{name}.mcap", live=address)
    if follower is None:
        return result.wall_time, 0
    output, _ = follower.communicate(timeout=60)
    return result.wall_time, int(output or 0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--no-client", action="store_true", help="serve, but with nobody connected")
    parser.add_argument("--follow", type=int, metavar="PORT", help=argparse.SUPPRESS)  # the client process
    args = parser.parse_args()
    if args.follow is not None:
        print(asyncio.run(follow(args.follow, timeout=120.0)))
        return
    off, on, received = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        one_run(folder, "warm-up", live=True, client=False)
        for index in range(args.runs):
            off.append(one_run(folder, f"off-{index}", live=False, client=False)[0])
            wall, messages = one_run(folder, f"on-{index}", live=True, client=not args.no_client)
            on.append(wall)
            received.append(messages)
    best_off, best_on = min(off), min(on)
    who = "nobody connected" if args.no_client else f"a client subscribed to every channel ({max(received)} messages received)"
    print(f"paper, 6001 ticks in process, best of {args.runs} (alternating):")
    print(f"live off: {best_off:.3f} s   (runs: {', '.join(f'{w:.2f}' for w in off)})")
    print(f"live on:  {best_on:.3f} s   (runs: {', '.join(f'{w:.2f}' for w in on)}), {who}")
    print(f"ratio on / off: {best_on / best_off:.3f}  (goal <= 1.10: {'met' if best_on <= 1.10 * best_off else 'NOT met'})")


if __name__ == "__main__":
    main()
