"""A live view of a running simulation: a Foxglove WebSocket server with the log's channels.

The server has a `foxglove.Context` of its own, apart from the file's, and the run log writer
logs each message to both. Why apart: a client that subscribes late must be sent the static
scene (paths and hulls, written once at the start) again, and in one shared context that
message would also reach the file. The SDK's `sink_id` cannot single out the server either:
a client's id is not its sink id, and the server's sink id is not exposed. In its own context
a re-sent scene goes to the server only; a client already subscribed gets the scene again,
which replaces its entities by id and changes nothing.

The server gets at most `STEPS_PER_SECOND` steps a second of wall time (the latest when one is
due; the file gets every step): a viewer draws some 60 frames a second, while an unpaced run
makes thousands of steps, and sending them all would cost the run a core of its own on both
ends of the socket (twice the paper's run time on two cores, `benchmarks/live_view.py`). A run
paced to real time (`--realtime`) at up to that many steps a second is served every step.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import foxglove
from foxglove.websocket import Capability, ChannelView, Client

from cosim import __version__
from cosim.errors import CosimError

STEPS_PER_SECOND = 50


class LiveView:
    """The server and the channels it shows. `keep` a static message to have it sent to every
    client that subscribes to its channel later; `broadcast_time` moves the clients' clock."""

    def __init__(self, host: str, port: int) -> None:
        self.context = foxglove.Context()
        self._static: dict[int, list[tuple[Any, Any, int]]] = {}
        self._lock = threading.Lock()  # on_subscribe runs on the server's thread
        try:
            self._server = foxglove.start_server(
                name=f"cosim-fleet {__version__}", host=host, port=port, context=self.context,
                server_listener=self, capabilities=[Capability.Time],
            )
        except RuntimeError as error:  # the SDK's error for an address it cannot bind
            raise CosimError(f"--live {host}:{port}: cannot serve there ({error})") from error
        self.host = host
        self._due = 0.0  # when the next step is to be served (time.monotonic)

    @property
    def port(self) -> int:
        return self._server.port

    def keep(self, channel: Any, message: Any, log_time: int) -> None:
        """Send `message` on `channel` now and to every later subscriber of the channel."""
        with self._lock:
            self._static.setdefault(channel.id(), []).append((channel, message, log_time))
        channel.log(message, log_time=log_time)

    def due(self) -> bool:
        """Is a step to be served now? True at most `STEPS_PER_SECOND` times a second."""
        now = time.monotonic()
        if now < self._due:
            return False
        self._due = now + 1.0 / STEPS_PER_SECOND
        return True

    def broadcast_time(self, log_time: int) -> None:
        self._server.broadcast_time(log_time)

    def close(self) -> None:
        self._server.stop()

    # -- foxglove.websocket.ServerListener ----------------------------------------------------

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        with self._lock:
            kept = list(self._static.get(channel.id, ()))
        for source, message, log_time in kept:
            source.log(message, log_time=log_time)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        """Nothing to undo: the server stops sending by itself."""
