"""Which Zenoh session each participant of a run is, and the check of every frame against it.

Each participant's liveliness token names its session (`alive/agent/<vessel>/<session id>`),
and every lockstep frame carries its sender's session id as its attachment. A receiver binds
each sender to the session of its token and takes a frame only if it comes from that session
and is the first and only one for its tick: in a correct run every edge, record and clock key
has exactly one publisher, which sends each tick once. Anything else (a second session claiming
a participant, a frame from a foreign session or with no id, a second frame for a tick) is an
intrusion, a fault that names the key and the session, never a silent first-wins.

A session id in an attachment is what the sender says; with TLS the access control makes sure
only the holder of a participant's certificate can put on its keys at all, and a copy of the
right id in a forged frame still shows as a second frame for its tick.
"""

from __future__ import annotations

from collections.abc import Callable

from cosim.errors import RunFault

ORCHESTRATOR_ROLE = ""  # the name the orchestrator's token binds (agents' are their vessel ids)


class Intrusion(RunFault):
    """A message or a session that is not the run's own: named, and the run stopped."""


def _who(name: str) -> str:
    return "the orchestrator" if name == ORCHESTRATOR_ROLE else f"agent {name}"


def _shown(origin: bytes) -> str:
    return f"session {origin.decode(errors='replace')}" if origin else "a session that gives no id"


class Sessions:
    """The session of each participant, as its liveliness token says.

    `certified` (a router with TLS) tells the common name of the certificate a session
    connected with, so a token is also checked against the certificate of its session;
    `on_bound` hears of each participant's session as it becomes known.
    """

    def __init__(
        self, certified: Callable[[str], str | None] | None = None, on_bound: Callable[[str], None] | None = None
    ) -> None:
        self._session: dict[str, bytes] = {}
        self._certified = certified
        self._on_bound = on_bound

    def __contains__(self, name: str) -> bool:
        return name in self._session

    def of(self, name: str) -> str | None:
        session = self._session.get(name)
        return None if session is None else session.decode()

    def by_name(self) -> dict[str, str]:
        return {name: session.decode() for name, session in self._session.items()}

    def alive(self, name: str, session: str) -> bool:
        """A token of `name` held by `session` appeared; True if it is news. Raises Intrusion if
        `name` already is another session, or if its certificate is another participant's."""
        bound = self._session.get(name)
        claimed = session.encode()
        if bound is not None and bound != claimed:
            raise Intrusion(f"two sessions claim to be {_who(name)}: {bound.decode()} and {session}")
        if self._certified is not None and name != ORCHESTRATOR_ROLE:
            holder = self._certified(session)
            if holder is not None and holder != name:
                raise Intrusion(f"session {session} claims to be {_who(name)} but holds the certificate of {holder!r}")
        self._session[name] = claimed
        if bound is None and self._on_bound is not None:
            self._on_bound(name)
        return bound is None

    def gone(self, name: str, session: str) -> bool:
        """The token of `name` held by `session` vanished; True if that was `name`'s session.
        The binding stays: frames it sent before leaving may still arrive, and no other session
        may take its name for the rest of the run."""
        return self._session.get(name) == session.encode()

    def is_from(self, name: str, origin: bytes) -> bool:
        """Whether a frame said to come from `origin` is from `name`'s session (the per-frame test)."""
        return self._session.get(name) == origin

    def check(self, name: str, key: str, tick: int, origin: bytes) -> None:
        """Raise Intrusion unless a frame said to come from `origin` is from `name`'s session."""
        bound = self._session.get(name)
        if bound is None:
            raise Intrusion(
                f"intruder on {key}: a frame for tick {tick} from {_shown(origin)} before {_who(name)} is known"
            )
        if origin != bound:
            raise Intrusion(
                f"intruder on {key}: a frame for tick {tick} from {_shown(origin)}, "
                f"but {_who(name)} is session {bound.decode()}"
            )


def second_frame(key: str, tick: int, origin: bytes, name: str) -> Intrusion:
    """A frame for a tick that already had its frame (or was already stepped) on `key`."""
    return Intrusion(
        f"intruder on {key}: a second frame for tick {tick}, from {_shown(origin)} "
        f"({_who(name)}'s own id: a replay or a forgery)"
    )
