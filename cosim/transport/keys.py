"""Key expressions of one run: the key space is the communication graph.

Every key lives under `<prefix>/<run_id>/`, so concurrent runs never see each other's traffic
and access control can be written per edge.
"""

from __future__ import annotations

from dataclasses import dataclass

FORBIDDEN_KEY_CHARS = frozenset("/*$#?")


def check_key_chunk(value: str, what: str) -> str:
    """A single key chunk must not contain Zenoh's separators or wildcards."""
    if not value or FORBIDDEN_KEY_CHARS & set(value):
        raise ValueError(f"{what} {value!r} cannot be used in a key expression (no / * $ # ? allowed)")
    return value


@dataclass(frozen=True)
class RunKeys:
    prefix: str
    run_id: str

    def __post_init__(self) -> None:
        for chunk in self.prefix.split("/"):
            check_key_chunk(chunk, "key prefix chunk")
        check_key_chunk(self.run_id, "run id")

    @property
    def root(self) -> str:
        return f"{self.prefix}/{self.run_id}"

    def edge(self, source: str, target: str) -> str:
        """Directed edge source -> target: only `source` publishes here, only `target` reads."""
        return f"{self.root}/edge/{source}/{target}"

    @property
    def clock(self) -> str:
        return f"{self.root}/clock"

    def record(self, vessel: str) -> str:
        return f"{self.root}/record/{vessel}"

    @property
    def records(self) -> str:
        return f"{self.root}/record/*"

    def status(self, vessel: str) -> str:
        """Where agent `vessel` answers status queries (the orchestrator asks when a record is late)."""
        return f"{self.root}/status/{vessel}"

    # Liveliness tokens name the session that holds them: `alive/agent/<vessel>/<session id>`.
    # Every receiver binds each sender to that session id, and every message carries its
    # sender's session id, so a message from any other session is told apart (and a second
    # session claiming a vessel is seen at once).

    def agent_alive(self, vessel: str, session: str) -> str:
        return f"{self.root}/alive/agent/{vessel}/{check_key_chunk(session, 'session id')}"

    def agent_alive_any(self, vessel: str) -> str:
        return f"{self.root}/alive/agent/{vessel}/*"

    @property
    def agents_alive(self) -> str:
        return f"{self.root}/alive/agent/*/*"

    def orchestrator_alive(self, session: str) -> str:
        return f"{self.root}/alive/orchestrator/{check_key_chunk(session, 'session id')}"

    @property
    def orchestrator_alive_any(self) -> str:
        return f"{self.root}/alive/orchestrator/*"

    def token_owner(self, token: str) -> tuple[str, str] | None:
        """(vessel id, session id) of an agent's token, ("", session id) of the orchestrator's,
        None for any other key."""
        head = f"{self.root}/alive/"
        if not token.startswith(head):
            return None
        parts = token[len(head):].split("/")
        if len(parts) == 3 and parts[0] == "agent":
            return parts[1], parts[2]
        if len(parts) == 2 and parts[0] == "orchestrator":
            return "", parts[1]
        return None
