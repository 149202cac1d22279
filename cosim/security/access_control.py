"""Zenoh access control of one run, generated from its communication graph.

The orchestrator's router applies it to every session that connects, knowing each by the common
name of the certificate it presented (mutual TLS). Everything not allowed is denied. Seen from
the router, vessel i may send (ingress):

- puts on `edge/i/j` for exactly its out-neighbours j, and on its own `record/i`;
- subscriptions to `edge/j/i` for exactly its in-neighbours j, and to the clock;
- its own liveliness token `alive/agent/i/<session>`, liveliness subscriptions to its
  neighbours' and the orchestrator's tokens, and its status queryable and replies `status/i`;

and may be sent (egress) exactly what those need: the puts of its in-edges and of the clock, the
subscriptions matching its own puts, its neighbours' and the orchestrator's tokens, and the
orchestrator's status query. Only the orchestrator, the router's own session (to which the
rules do not apply: they filter what crosses links), puts on the clock.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from cosim.transport.keys import RunKeys

INGRESS, EGRESS = "ingress", "egress"


def _rule(rule_id: str, flow: str, messages: Sequence[str], key_exprs: Iterable[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": list(messages), "key_exprs": list(key_exprs)}


def vessel_rules(keys: RunKeys, vessel: str, in_neighbours: Sequence[str], out_neighbours: Sequence[str]) -> list[dict[str, Any]]:
    """What vessel `vessel` may send to the router and be sent by it: its edges, nothing else."""
    neighbours = sorted(set(in_neighbours) | set(out_neighbours))
    tokens = [keys.agent_alive_any(n) for n in neighbours] + [keys.orchestrator_alive_any]
    out_edges = [keys.edge(vessel, target) for target in sorted(out_neighbours)]
    in_edges = [keys.edge(source, vessel) for source in sorted(in_neighbours)]
    v = vessel
    rules = [
        _rule(f"{v} puts its out-edges and record", INGRESS, ["put"], [*out_edges, keys.record(v)]),
        _rule(f"{v} subscribes to its in-edges and the clock", INGRESS, ["declare_subscriber"], [*in_edges, keys.clock]),
        _rule(f"{v} declares its token", INGRESS, ["liveliness_token"], [keys.agent_alive_any(v)]),
        _rule(f"{v} watches its neighbours' and the orchestrator's tokens", INGRESS, ["declare_liveliness_subscriber"], tokens),
        _rule(f"{v} answers status queries", INGRESS, ["declare_queryable", "reply"], [keys.status(v)]),
        _rule(f"{v} gets its in-edges and the clock", EGRESS, ["put"], [*in_edges, keys.clock]),
        _rule(f"{v} learns who reads its puts", EGRESS, ["declare_subscriber"], [*out_edges, keys.record(v)]),
        _rule(f"{v} sees its neighbours' and the orchestrator's tokens", EGRESS, ["liveliness_token"], tokens),
        _rule(f"{v} is asked its status", EGRESS, ["query"], [keys.status(v)]),
    ]
    return [rule for rule in rules if rule["key_exprs"]]


def access_control(keys: RunKeys, vessels: Sequence[str], edges: Iterable[tuple[str, str]]) -> dict[str, Any]:
    """The `access_control` section of the router's Zenoh configuration for a run of `vessels`
    on the directed `edges` (source, target)."""
    edges = list(edges)
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for vessel in vessels:
        ins = [s for s, t in edges if t == vessel]
        outs = [t for s, t in edges if s == vessel]
        own = vessel_rules(keys, vessel, ins, outs)
        rules += own
        subjects.append({"id": vessel, "cert_common_names": [vessel]})
        policies.append({"id": vessel, "rules": [rule["id"] for rule in own], "subjects": [vessel]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
