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

    def agent_alive(self, vessel: str) -> str:
        return f"{self.root}/alive/agent/{vessel}"

    @property
    def agents_alive(self) -> str:
        return f"{self.root}/alive/agent/*"

    @property
    def orchestrator_alive(self) -> str:
        return f"{self.root}/alive/orchestrator"
