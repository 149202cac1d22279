"""A TCP relay that delays and stalls what it forwards: a slow, bursty real link for runs across
network namespaces, where the kernel has no netem.

Each accepted connection is paired with one to the target. Every chunk read on either side is
written to the other a seeded delay after it arrived, never before the chunk ahead of it (TCP is
a byte stream: reordering would corrupt it, so only timing changes), and all forwarding pauses
for `--stall-ms` at the start of every `--stall-every-ms`. It listens on and dials only loopback
or the namespaces' test subnet, and it is bounded: the target must answer within 5 s, the relay
exits after `--lifetime` seconds at most, and on SIGTERM it prints its counters (one JSON line
after its "listening" line) and exits.

    python tcp_relay.py --listen 10.213.7.2:7447 --target 10.213.7.1:7447 --delay-ms 2 --jitter-ms 3
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import ipaddress
import json
import random
import select
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from netns import TEST_SUBNET

CHUNK = 65536
QUEUE_CHUNKS = 256  # chunks held per direction before reading stops: back-pressure, not memory
CONNECT_TIMEOUT = 5.0


@dataclass
class Counters:
    """What the relay did, for the test to check that the impairment was really applied."""

    connections: int = 0
    refused_by_target: int = 0
    chunks: int = 0
    bytes_to_target: int = 0
    bytes_from_target: int = 0
    stalls: int = 0  # stall windows that held back at least one chunk
    stalled_s: float = 0.0  # time writers spent held by stalls, summed over writers
    delayed_s: float = 0.0  # time chunks spent waiting for their delay, summed


@dataclass(frozen=True)
class Impairment:
    delay_s: float
    jitter_s: float
    stall_every_s: float
    stall_s: float


class Relay:
    """The connections of one listening relay, their counters, and the stall schedule they share
    (windows from the relay's start; the delays drawn from one seeded generator in arrival order)."""

    def __init__(self, target: tuple[str, int], impairment: Impairment, seed: int) -> None:
        self.target = target
        self.impairment = impairment
        self.random = random.Random(seed)
        self.counters = Counters()
        self.stalled_windows: set[int] = set()
        self.started = time.monotonic()

    def stall_end(self, now: float) -> tuple[int, float] | None:
        """The stall window `now` falls in and when it ends, or None outside every window."""
        every, stall = self.impairment.stall_every_s, self.impairment.stall_s
        if stall <= 0:
            return None
        window, into = divmod(now - self.started, every)
        return (int(window), self.started + window * every + stall) if into < stall else None

    async def handle(self, client_reader: asyncio.StreamReader, client_writer: asyncio.StreamWriter) -> None:
        self.counters.connections += 1
        try:
            target_reader, target_writer = await asyncio.wait_for(asyncio.open_connection(*self.target), CONNECT_TIMEOUT)
        except (TimeoutError, OSError):
            self.counters.refused_by_target += 1  # not listening yet: the client retries
            client_writer.close()
            return
        await asyncio.gather(
            self.pipe(client_reader, target_writer, "bytes_to_target"),
            self.pipe(target_reader, client_writer, "bytes_from_target"),
        )

    async def pipe(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, counter: str) -> None:
        """One direction: a reader stamps each chunk with its release time, a writer forwards it
        then (later if a stall window is open), in order. When the writer is done (end of stream
        or a broken peer) it closes its side and stops the reader, so nothing waits on a full queue."""
        queue: asyncio.Queue[tuple[float, bytes] | None] = asyncio.Queue(QUEUE_CHUNKS)

        async def read() -> None:
            release = 0.0
            try:
                while chunk := await reader.read(CHUNK):
                    delay = self.impairment.delay_s + self.random.uniform(0.0, self.impairment.jitter_s)
                    release = max(time.monotonic() + delay, release)
                    await queue.put((release, chunk))
            except OSError:
                pass
            await queue.put(None)

        async def write() -> None:
            try:
                while (item := await queue.get()) is not None:
                    release, chunk = item
                    wait = release - time.monotonic()
                    if wait > 0:
                        self.counters.delayed_s += wait
                        await asyncio.sleep(wait)
                    if (stall := self.stall_end(time.monotonic())) is not None:
                        window, until = stall
                        held = max(until - time.monotonic(), 0.0)
                        self.stalled_windows.add(window)
                        self.counters.stalls = len(self.stalled_windows)
                        self.counters.stalled_s += held
                        await asyncio.sleep(held)
                    writer.write(chunk)
                    await writer.drain()
                    self.counters.chunks += 1
                    setattr(self.counters, counter, getattr(self.counters, counter) + len(chunk))
            except OSError:
                pass
            finally:
                writer.close()

        reading = asyncio.create_task(read())
        await write()
        reading.cancel()


def endpoint(text: str) -> tuple[str, int]:
    """HOST:PORT, HOST on loopback or in the test subnet: the relay never reaches further."""
    host, _, port = text.rpartition(":")
    address = ipaddress.ip_address(host)
    if not (address.is_loopback or address in ipaddress.ip_network(f"{TEST_SUBNET}.0/24")):
        raise argparse.ArgumentTypeError(f"{host} is neither loopback nor in {TEST_SUBNET}.0/24")
    return host, int(port)


async def serve(arguments: argparse.Namespace) -> Counters:
    impairment = Impairment(arguments.delay_ms / 1000, arguments.jitter_ms / 1000,
                            arguments.stall_every_ms / 1000, arguments.stall_ms / 1000)
    relay = Relay(arguments.target, impairment, arguments.seed)
    server = await asyncio.start_server(relay.handle, *arguments.listen)
    stop = asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
    print("listening", flush=True)
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(stop.wait(), arguments.lifetime)
    server.close()  # open connections are cancelled with the loop
    return relay.counters


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--listen", type=endpoint, required=True)
    parser.add_argument("--target", type=endpoint, required=True)
    parser.add_argument("--delay-ms", type=float, default=0.0, help="fixed delay of every chunk")
    parser.add_argument("--jitter-ms", type=float, default=0.0, help="plus a seeded uniform part up to this")
    parser.add_argument("--stall-every-ms", type=float, default=1000.0)
    parser.add_argument("--stall-ms", type=float, default=0.0, help="forwarding paused this long every period")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--lifetime", type=float, default=120.0, help="seconds before the relay exits regardless")
    arguments = parser.parse_args()
    if not 0 <= arguments.stall_ms < arguments.stall_every_ms:
        parser.error("--stall-ms must be at least 0 and below --stall-every-ms")
    print(json.dumps(asdict(asyncio.run(serve(arguments)))), flush=True)


def relay_argv(listen: str, target: str, *, delay_ms: float, jitter_ms: float, stall_every_ms: float,
               stall_ms: float, seed: int, lifetime: float) -> list[str]:
    """The command that runs this relay (in the namespace the caller starts it in)."""
    return [sys.executable, str(Path(__file__).resolve()), "--listen", listen, "--target", target,
            "--delay-ms", str(delay_ms), "--jitter-ms", str(jitter_ms), "--stall-every-ms", str(stall_every_ms),
            "--stall-ms", str(stall_ms), "--seed", str(seed), "--lifetime", str(lifetime)]


def wait_listening(relay: subprocess.Popen, timeout: float = 10.0) -> None:
    """Until the relay (started with text pipes) has bound its port, so nobody dials it too soon."""
    ready, _, _ = select.select([relay.stdout], [], [], timeout)
    line = relay.stdout.readline() if ready else ""
    if line.strip() != "listening":
        relay.kill()
        _, errors = relay.communicate(timeout=10)
        raise RuntimeError(f"the relay did not start listening within {timeout} s: {line}{errors}")


def stop_relay(relay: subprocess.Popen, timeout: float = 10.0) -> dict[str, float]:
    """End the relay and return its counters (a Counters as a dict)."""
    relay.send_signal(signal.SIGTERM)
    output, errors = relay.communicate(timeout=timeout)
    if relay.returncode != 0:
        raise RuntimeError(f"the relay exited with {relay.returncode}: {errors}")
    return json.loads(output.splitlines()[-1])


if __name__ == "__main__":
    main()
