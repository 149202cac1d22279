"""A rogue Zenoh session for the security tests: it joins a run's network, listens to the clock
and forges frames for the coming ticks on the keys it is told to.

Run as a script (one process, ended by the test that starts it); bounded in time (`--duration`)
and in the number of frames it forges (`--max-frames`). It prints one JSON line when its session
is open ({"zid": ...}, or {"refused": "..."} when it cannot connect) and one when it ends (what it
saw and sent), so the test can name it and tell what it did.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import threading
import time

import zenoh

_TICK = struct.Struct("<q")  # cosim.transport.frames: a frame is its tick, then its payload
FORGED_PAYLOAD = struct.pack("<d", 1.0e6)  # a xi nobody would send


def config(args: argparse.Namespace) -> zenoh.Config:
    cfg = zenoh.Config()

    def put(key: str, value: object) -> None:
        cfg.insert_json5(key, json.dumps(value))

    put("mode", args.mode)
    put("connect/endpoints", args.connect)
    put("listen/endpoints", args.listen)
    put("scouting/multicast/enabled", False)
    put("connect/timeout_ms", int(args.connect_timeout * 1000))
    put("connect/exit_on_failure", True)
    if args.mode == "peer":
        put("scouting/gossip/enabled", True)
        put("scouting/gossip/autoconnect", {"router": [], "peer": ["router", "peer"]})
    if args.ca:
        tls = {"root_ca_certificate": args.ca, "enable_mtls": True, "verify_name_on_connect": True}
        if args.certificate:
            tls |= {"connect_certificate": args.certificate, "connect_private_key": args.key}
        put("transport/link/tls", tls)
    return cfg


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", default="peer", choices=["peer", "client"])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect-timeout", type=float, default=3.0)
    parser.add_argument("--ca", help="root CA certificate (a TLS rogue)")
    parser.add_argument("--certificate", help="the certificate it presents (a TLS rogue)")
    parser.add_argument("--key", help="the key of that certificate")
    parser.add_argument("--clock", required=True, help="the run's clock key")
    parser.add_argument("--forge", action="append", default=[], help="a key to forge frames on (repeatable)")
    parser.add_argument("--ahead", type=int, default=3, help="forge frames for this many ticks after each clock")
    parser.add_argument("--from-tick", type=int, default=0, help="forge only from this clock tick on")
    parser.add_argument("--attachment", help="session id to claim in each frame's attachment (default: none)")
    parser.add_argument("--forge-clock", action="store_true", help="also put clock ticks ahead of the real clock")
    parser.add_argument("--token", help="a liveliness token to declare (claiming to be a participant)")
    parser.add_argument("--max-frames", type=int, default=2000)
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    zenoh.init_log_from_env_or("error")
    try:
        session = zenoh.open(config(args))
    except zenoh.ZError as error:
        print(json.dumps({"refused": str(error)}), flush=True)
        return 3
    print(json.dumps({"zid": str(session.zid())}), flush=True)
    attachment = args.attachment.encode() if args.attachment else None
    publishers = [session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK) for key in args.forge]
    clock_publisher = session.declare_publisher(args.clock) if args.forge_clock else None
    lock = threading.Lock()
    seen = {"clocks": 0, "frames": 0, "clock_frames": 0, "last_tick": -1, "stopped": False}
    done = threading.Event()
    token = session.liveliness().declare_token(args.token) if args.token else None

    def on_clock(sample: zenoh.Sample) -> None:
        (tick,) = _TICK.unpack_from(sample.payload.to_bytes())
        with lock:
            seen["clocks"] += 1
            if tick == -1:  # the run's stop: nothing left to forge
                seen["stopped"] = True
                done.set()
            seen["last_tick"] = max(seen["last_tick"], tick)
            if tick < args.from_tick or done.is_set():
                return
            for ahead in range(1, args.ahead + 1):
                for publisher in publishers:
                    if seen["frames"] >= args.max_frames:
                        done.set()
                        return
                    publisher.put(_TICK.pack(tick + ahead) + FORGED_PAYLOAD, attachment=attachment)
                    seen["frames"] += 1
            if clock_publisher is not None and seen["clock_frames"] < args.max_frames:
                clock_publisher.put(_TICK.pack(tick + 5), attachment=attachment)
                seen["clock_frames"] += 1

    subscriber = session.declare_subscriber(args.clock, on_clock, allowed_origin=zenoh.Locality.REMOTE)
    give_up = time.monotonic() + args.duration
    while time.monotonic() < give_up and not done.is_set():
        time.sleep(0.05)
    matching = [p.matching_status.matching for p in publishers]
    subscriber.undeclare()
    if token is not None:
        token.undeclare()
    with lock:
        print(json.dumps({**seen, "matching": matching}), flush=True)
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
