"""The scenario's `links` section: seeded link models per directed edge (loss, delay, period).

    links:
      default: {loss: {model: bernoulli, p: 0.3}}      # every directed edge
      edges:                                            # overrides, keyed source->target
        v1->v2:
          loss: {model: gilbert_elliott, p_good_to_bad: 0.05, p_bad_to_good: 0.5, loss_good: 0.0, loss_bad: 1.0}
          delay: {ticks: 2, jitter_ticks: 3}
          period: 5

An override replaces the default's keys it names (`loss`, `delay`, `period`, each as a whole)
and keeps the others. Without the section every edge delivers every message at its tick, and
the run is the one before links existed, bit for bit. The models themselves
(`cosim.transport.links`) draw from the scenario's seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, ValidationInfo, WrapValidator, model_validator

from agents.graph import topology_edges
from cosim.config.fields import NonNegativeInt, Number, PositiveInt, StrictModel, located, model_for_type
from cosim.transport.links import Bernoulli, GilbertElliott, LinkParams, LinkPlan

_PROBABILITY = ("p", "p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad")


class BernoulliLoss(StrictModel):
    """Each message lost independently with probability `p`."""

    model: Literal["bernoulli"]
    p: Number


class GilbertElliottLoss(StrictModel):
    """Bursty loss: a good and a bad state (starting good), each with its own loss probability."""

    model: Literal["gilbert_elliott"]
    p_good_to_bad: Number
    p_bad_to_good: Number
    loss_good: Number = 0.0
    loss_bad: Number = 1.0


class DelaySpec(StrictModel):
    """A message sent at tick k arrives at k + ticks + j, j uniform in 0..jitter_ticks."""

    ticks: NonNegativeInt = 0
    jitter_ticks: NonNegativeInt = 0


LOSS_MODELS = {"bernoulli": BernoulliLoss, "gilbert_elliott": GilbertElliottLoss}


def _choose_loss_model(value: Any, handler: Any) -> BernoulliLoss | GilbertElliottLoss | None:
    """Validate a loss by the model its `model` key names, so that a loss given without one
    (`--set links.default.loss.p=0.3` on a scenario without a loss) says which to name."""
    if value is None or isinstance(value, (BernoulliLoss, GilbertElliottLoss)):
        return value
    what = "a loss model: a mapping with a 'model' key"
    return model_for_type(value, LOSS_MODELS, what, key="model").model_validate(value)


class LinkSpec(StrictModel):
    loss: Annotated[BernoulliLoss | GilbertElliottLoss | None, WrapValidator(_choose_loss_model)] = None
    delay: DelaySpec = Field(default_factory=DelaySpec)
    period: PositiveInt = 1  # a message every `period` ticks (ticks 0, period, 2 period, ...)

    def params(self) -> LinkParams:
        loss = self.loss
        model: Bernoulli | GilbertElliott | None = None
        if isinstance(loss, BernoulliLoss):
            model = Bernoulli(loss.p)
        elif isinstance(loss, GilbertElliottLoss):
            model = GilbertElliott(loss.p_good_to_bad, loss.p_bad_to_good, loss.loss_good, loss.loss_bad)
        return LinkParams(model, self.delay.ticks, self.delay.jitter_ticks, self.period)

    def check(self, at: tuple[str, ...], steps: int) -> None:
        if self.loss is not None:
            for name in _PROBABILITY:
                value = getattr(self.loss, name, None)
                if value is not None and not 0.0 <= value <= 1.0:
                    raise located(f"expected a probability in [0, 1], got {value:g}", (*at, "loss", name))
        longest = self.delay.ticks + self.delay.jitter_ticks
        if longest > steps:
            key = "ticks" if self.delay.ticks > steps else "jitter_ticks"
            raise located(
                f"delay of up to {longest} ticks is longer than the run ({steps} ticks): nothing would arrive",
                (*at, "delay", key),
            )


class LinksSpec(StrictModel):
    default: LinkSpec = Field(default_factory=LinkSpec)
    edges: dict[str, LinkSpec] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _overrides_over_default(self) -> LinksSpec:
        """Each override becomes the whole link it describes (the default's keys it does not
        name laid under it), so the resolved scenario states every edge's link in full and
        reads back to the same links."""
        merged = {
            name: self.default.model_copy(update={key: getattr(override, key) for key in override.model_fields_set})
            for name, override in self.edges.items()
        }
        object.__setattr__(self, "edges", merged)
        return self

    def link(self, source: str, target: str) -> LinkSpec:
        """The edge's link: its override laid over the default, or the default."""
        return self.edges.get(f"{source}->{target}", self.default)

    def plan(self, seed: int, edges: Sequence[tuple[str, str]]) -> LinkPlan:
        return LinkPlan(seed, {(a, b): self.link(a, b).params() for a, b in edges})


def _directed_edges(data: dict[str, Any]) -> set[str] | None:
    """The graph's directed edges as `a->b`, from the fields validated before `links`."""
    vessels, graph = data.get("vessels"), data.get("graph")
    if vessels is None or graph is None:
        return None
    ids = [vessel.id for vessel in vessels]
    if graph.edges is not None:
        pairs = list(graph.edges)
    else:
        pairs = [(ids[i], ids[j]) for i, j in topology_edges(graph.topology, len(ids))]
    return {f"{a}->{b}" for x, y in pairs for a, b in ((x, y), (y, x))}


def _check_links(value: LinksSpec | None, info: ValidationInfo) -> LinksSpec | None:
    if value is None:
        return None
    time = info.data.get("time")
    steps = time.steps if time is not None else None
    if steps is not None:
        value.default.check(("default",), steps)
    known = _directed_edges(info.data)
    for name in value.edges:
        if known is not None and name not in known:
            listed = ", ".join(sorted(known)) or "none"
            raise located(f"edge {name!r} is not in the graph (its directed edges: {listed})", ("edges", name))
        if steps is not None:
            value.link(*name.split("->", 1)).check(("edges", name), steps)
    return value


#: The `links` field of `Scenario` (after `time`, `vessels` and `graph`, which it is checked against).
LinksField = Annotated[LinksSpec | None, AfterValidator(_check_links)]
