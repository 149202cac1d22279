"""The scenario: one validated, immutable description of a run.

Defaults live here (and in the section models this module uses) and nowhere else; they are
the paper's section-7 values where the paper has one. `cosim.plan.make_plan` resolves a
scenario once into the plain values the rest of the system consumes.
"""

from __future__ import annotations

import math
import string
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from agents.errors import ControllerSettingsError
from agents.graph import topology_edges
from agents.vessel_agent import VESSEL_OUTPUTS
from cosim.config.fields import (
    Flag,
    NonNegativeInt,
    NonNegativeNumber,
    Number,
    PositiveInt,
    PositiveNumber,
    ScenarioName,
    StrictModel,
    Text,
    VesselId,
    expected,
    fixed_list,
    located,
    pattern_text,
)
from cosim.config.fleet import expand_fleet
from cosim.config.fmu import FmuSpec
from cosim.config.links import LinksField
from cosim.config.merge import deep_merge
from cosim.config.paths import PathSpec, build_path
from cosim.config.yaml_io import dump_yaml
from cosim.controllers.registry import ControllerField, default_controller
from cosim.controllers.spec import ControllerSpec
from cosim.transport.keys import FORBIDDEN_KEY_CHARS

#: Relative tolerance on duration / step being a whole number of steps.
STEP_TOLERANCE = 1e-9
LOG_PLACEHOLDERS = ("name", "run_id", "seed")


class TimeSpec(StrictModel):
    """Lockstep clock: macro step h (the communication step: one exchange and one record per
    tick) and run length, both in seconds; and the control step, at which each agent runs its
    law and steps its plant between exchanges, neighbours' data held (default: h; it must
    divide h)."""

    step: PositiveNumber = 0.1
    duration: PositiveNumber = 600.0
    # Left out of the resolved scenario when not set, so that scenarios (and the case ids hashed
    # from them) stay as they were before the key.
    control_step: PositiveNumber | None = Field(default=None, exclude_if=lambda v: v is None)

    @model_validator(mode="after")
    def _whole_number_of_steps(self) -> TimeSpec:
        ratio = self.duration / self.step
        if abs(ratio - round(ratio)) > STEP_TOLERANCE * max(1.0, ratio) or round(ratio) < 1:
            raise located(
                f"expected a whole number of steps of {self.step:g} s, "
                f"got {self.duration:g} s = {ratio:.10g} steps",
                ("duration",),
            )
        if self.control_step is not None:
            ratio = self.step / self.control_step
            if abs(ratio - round(ratio)) > STEP_TOLERANCE * ratio or round(ratio) < 1:
                raise located(
                    f"expected a divisor of time.step = {self.step:g} s, got {self.control_step:g} s",
                    ("control_step",),
                )
        return self

    @property
    def steps(self) -> int:
        return round(self.duration / self.step)

    @property
    def control_period(self) -> float:
        """The control step in seconds: `control_step`, or `step` when it is not set or is
        `step` to within the tolerance (one sub-step: the run is the one without the key)."""
        return self.step if self.sub_steps == 1 else self.control_step

    @property
    def sub_steps(self) -> int:
        """Control steps per macro step (1 when `control_step` is not set)."""
        return 1 if self.control_step is None else round(self.step / self.control_step)


class CurrentSpec(StrictModel):
    """The true constant ocean current (inertial, m/s): the plant's, unknown to controllers.

    Given in polar form (`speed`, `direction_deg`, counter-clockwise from the x axis), the polar
    form defines the current and (u_c, v_c) follow from it: so a sweep over speed and direction
    works on any base scenario, whichever form the base states.
    """

    u_c: Number = 0.0
    v_c: Number = 0.0
    speed: NonNegativeNumber | None = None
    direction_deg: Number | None = None

    @model_validator(mode="after")
    def _polar_form_defines_the_current(self) -> CurrentSpec:
        if (self.speed is None) != (self.direction_deg is None):
            missing = "direction_deg" if self.direction_deg is None else "speed"
            raise located("expected both speed and direction_deg for a current in polar form", (missing,))
        if self.speed is not None:
            angle = math.radians(self.direction_deg)
            object.__setattr__(self, "u_c", self.speed * math.cos(angle))
            object.__setattr__(self, "v_c", self.speed * math.sin(angle))
        return self


class InitialState(StrictModel):
    """Plant start values: eta = (x, y, psi) inertial, nu_r = (u_r, v_r, r) body, relative."""

    x: Number = 0.0
    y: Number = 0.0
    psi: Number = 0.0
    u_r: Number = 0.0
    v_r: Number = 0.0
    r: Number = 0.0

    def values(self) -> tuple[float, ...]:
        """In canonical output order (x, y, psi, u_r, v_r, r)."""
        return tuple(getattr(self, name) for name in VESSEL_OUTPUTS)


class InitialController(StrictModel):
    """Path parameter gamma(0) and its rate; a null rate means R v_L (on speed from the start)."""

    gamma: Number = 0.0
    gamma_dot: Number | None = None


class InitialEstimates(StrictModel):
    nu_c_hat: fixed_list(2, "a list of 2 numbers (u_c, v_c)")
    phi_hat: fixed_list(4, "a list of 4 numbers (X_uu, Y_uv, Y_ur, N_rr)")


def _plain(value: Any) -> Any:
    """A copy of YAML-like data sharing nothing with `value`: mappings as dicts, sequences as lists."""
    if isinstance(value, Mapping):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value


def _controller_override(value: object) -> object:
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise expected("a mapping of this vessel's own controller settings (laid over the controller section)")
    return _plain(value)


def _as_validated(section: ControllerSpec, override: Mapping[str, Any]) -> dict[str, Any]:
    """The keys `override` states, with the values `section` (validated with it) has for them:
    numbers as the floats they became, so equal settings are written alike."""

    def pick(full: Any, given: Any) -> Any:
        if isinstance(full, Mapping) and isinstance(given, Mapping):
            return {key: pick(full[key], value) for key, value in given.items()}
        return full

    return pick(section.model_dump(mode="json"), override)


#: A vessel's own controller settings: a partial `controller` section, laid over the scenario's
#: by the merge rule and validated as a whole by `Scenario` (it alone knows the fleet's type).
VesselController = Annotated[dict[Any, Any] | None, BeforeValidator(_controller_override)]


class VesselSettings(StrictModel):
    """What a vessel entry may state besides its id and path, hence what fleet_defaults may."""

    R: PositiveNumber = 1.0
    initial: InitialState = Field(default_factory=InitialState)
    initial_controller: InitialController = Field(default_factory=InitialController)
    initial_estimates: InitialEstimates | None = None
    fmu: FmuSpec = Field(default_factory=FmuSpec)
    controller: VesselController = None


class VesselIdentity(StrictModel):
    id: VesselId
    path: PathSpec


class Vessel(VesselSettings, VesselIdentity):
    """One vessel, with fleet_defaults already merged in (fields: id, path, then settings)."""


def _edge(value: object) -> object:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or not all(isinstance(end, str) for end in value)
    ):
        raise expected("an edge [id, id] (a pair of vessel ids)")
    return value


EdgeIds = Annotated[tuple[str, str], BeforeValidator(_edge)]


class GraphSpec(StrictModel):
    """Undirected communication graph: explicit edges, or a named topology over `vessels` in
    their listed order (star: the first vessel is the hub). To replace an inherited one,
    set the other key to null."""

    edges: tuple[EdgeIds, ...] | None = None
    topology: Literal["line", "ring", "star", "complete"] | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> GraphSpec:
        if (self.edges is None) == (self.topology is None):
            raise located("give exactly one of 'edges' or 'topology'")
        return self


def _key_prefix(value: object) -> object:
    if (
        not isinstance(value, str)
        or not value
        or any(not chunk or FORBIDDEN_KEY_CHARS & set(chunk) for chunk in value.split("/"))
    ):
        raise expected("a Zenoh key prefix: '/'-separated chunks without * $ # ?")
    return value


Endpoint = pattern_text(r"[a-z][a-z0-9-]*/\S+", "an endpoint like 'tcp/127.0.0.1:7447'")


def _key_folder(value: object) -> object:
    """The run's key folder (`cosim keys init`), made absolute against the working directory."""
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip():
        raise expected("a key folder made by `cosim keys init`, or null")
    return str(Path(value).expanduser().resolve())


class ZenohSpec(StrictModel):
    prefix: Annotated[str, BeforeValidator(_key_prefix)] = "cosim"
    mode: Literal["peer", "client", "router"] = "peer"
    listen: tuple[Endpoint, ...] = ()
    connect: tuple[Endpoint, ...] = ()
    multicast_scouting: Flag = False
    # Mutual TLS with per-edge access control (README "Security"); left out of the resolved
    # scenario when not set, so that scenarios (and case ids hashed from them) stay as they were.
    tls: Annotated[str | None, BeforeValidator(_key_folder)] = Field(default=None, exclude_if=lambda v: v is None)


class TransportSpec(StrictModel):
    kind: Literal["inprocess", "zenoh"] = "inprocess"
    deadline: PositiveNumber = 10.0  # s an agent may take over one tick before it is named silent
    start_timeout: PositiveNumber = 60.0  # s for every agent to be up (agents started by hand)
    zenoh: ZenohSpec = Field(default_factory=ZenohSpec)

    @model_validator(mode="after")
    def _client_can_reach_router(self) -> TransportSpec:
        z = self.zenoh
        if self.kind == "zenoh" and z.mode == "client" and not z.connect and not z.multicast_scouting:
            raise located(
                "expected a router endpoint for a zenoh client (multicast scouting is off)",
                ("zenoh", "connect"),
            )
        return self


class LogSpec(StrictModel):
    """Where the MCAP log goes: relative to the working directory of the run."""

    path: Text = "runs/{name}-{run_id}.mcap"
    flush_every: PositiveInt = 10
    # Of the file's chunks: float64 records shrink little (lz4 about 20 %, zstd 27 %) for a
    # fifth more time writing each step (cosim.log.writer.COMPRESSIONS).
    compression: Literal["none", "lz4", "zstd"] = "none"
    figures: Flag = True

    @field_validator("path")
    @classmethod
    def _known_placeholders(cls, value: str) -> str:
        allowed = ", ".join("{" + name + "}" for name in LOG_PLACEHOLDERS)
        try:
            fields = [field for _, field, _, _ in string.Formatter().parse(value) if field is not None]
        except ValueError:
            raise expected(f"a file name with placeholders {allowed}") from None
        if not value or any(field not in LOG_PLACEHOLDERS for field in fields):
            raise expected(f"a file name with placeholders {allowed}")
        return value

    def format(self, name: str, run_id: str, seed: int) -> Path:
        return Path(self.path.format(name=name, run_id=run_id, seed=seed))


class Scenario(StrictModel):
    name: ScenarioName
    description: Text = ""
    seed: NonNegativeInt = 0
    time: TimeSpec = Field(default_factory=TimeSpec)
    current: CurrentSpec = Field(default_factory=CurrentSpec)
    fleet_defaults: VesselSettings = Field(default_factory=VesselSettings)
    vessels: tuple[Vessel, ...]
    graph: GraphSpec = Field(default_factory=lambda: GraphSpec(topology="line"))
    controller: ControllerField = Field(default_factory=default_controller)
    transport: TransportSpec = Field(default_factory=TransportSpec)
    log: LogSpec = Field(default_factory=LogSpec)
    links: LinksField = Field(default=None, exclude_if=lambda v: v is None)  # cosim.config.links

    @classmethod
    def _normalise_input(cls, data: Any) -> Any:
        """Expand a `fleet` section into the vessel entries it generates (`cosim.config.fleet`),
        then lay fleet_defaults under every vessel entry (deep merge; the vessel's keys win)."""
        if isinstance(data, Mapping):
            data = expand_fleet(data, cls.model_fields)
        if not isinstance(data, Mapping) or not isinstance(data.get("vessels"), (list, tuple)):
            return data
        defaults = data.get("fleet_defaults", {})
        if isinstance(defaults, BaseModel):
            defaults = defaults.model_dump()
        if not isinstance(defaults, Mapping):
            return data
        merged = dict(data)
        merged["vessels"] = [
            deep_merge(defaults, vessel) if isinstance(vessel, Mapping) else vessel
            for vessel in data["vessels"]
        ]
        return merged

    @field_validator("vessels", mode="before")
    @classmethod
    def _at_least_one(cls, value: Any) -> Any:
        if isinstance(value, (list, tuple)) and not value:
            raise expected("a list of at least one vessel")
        return value

    @model_validator(mode="after")
    def _fleet_is_consistent(self) -> Scenario:
        ids = [vessel.id for vessel in self.vessels]
        first: dict[str, int] = {}
        for index, vessel_id in enumerate(ids):
            if vessel_id in first:
                raise located(
                    f"duplicate vessel id {vessel_id!r} (also vessels[{first[vessel_id]}].id)",
                    ("vessels", index, "id"),
                )
            first[vessel_id] = index
        self._check_graph(ids)
        for index, vessel in enumerate(self.vessels):
            try:
                build_path(vessel.path)
            except ControllerSettingsError as error:
                raise located(str(error), ("vessels", index, "path")) from None
        self.controller.check_fleet(self)
        self._check_vessel_controllers()
        return self

    def _check_vessel_controllers(self) -> None:
        """Every vessel's own controller mapping, laid over the controller section, is valid
        (fleet_defaults' first, so that a problem there is named there)."""
        sections = [(("fleet_defaults", "controller"), self.fleet_defaults.controller)]
        sections += [(("vessels", index, "controller"), v.controller) for index, v in enumerate(self.vessels)]
        for at, override in sections:
            if override is None:
                continue
            try:
                self.controller.for_vessel(override)
            except PydanticCustomError as error:
                context = error.context or {}
                raise located(str(context.get("message", error)), (*at, *context.get("at", ()))) from None

    def _check_graph(self, ids: list[str]) -> None:
        if self.graph.edges is None:
            try:
                topology_edges(self.graph.topology, len(ids))
            except ControllerSettingsError as error:
                raise located(str(error), ("graph", "topology")) from None
            return
        seen: dict[frozenset[str], int] = {}
        for index, (a, b) in enumerate(self.graph.edges):
            at = ("graph", "edges", index)
            for end in (a, b):
                if end not in ids:
                    raise located(
                        f"unknown vessel id {end!r} (the vessels are {', '.join(ids)})", at
                    )
            if a == b:
                raise located(f"self-loop: an edge joins two different vessels, got [{a}, {a}]", at)
            pair = frozenset((a, b))
            if pair in seen:
                raise located(f"duplicate edge {a}-{b} (same as graph.edges[{seen[pair]}])", at)
            seen[pair] = index

    @property
    def steps(self) -> int:
        """Number of macro steps of the run."""
        return self.time.steps

    def edge_indices(self) -> list[tuple[int, int]]:
        """Undirected edges as (i, j), i < j, over the order of `vessels`."""
        if self.graph.edges is None:
            return topology_edges(self.graph.topology, len(self.vessels))
        index = {vessel.id: i for i, vessel in enumerate(self.vessels)}
        pairs = ((index[a], index[b]) for a, b in self.graph.edges)
        return [(min(i, j), max(i, j)) for i, j in pairs]

    def controller_of(self, index: int) -> ControllerSpec:
        """The controller section of vessel `index`: the scenario's, with the vessel's own
        `controller` mapping (fleet_defaults' included) laid over it."""
        override = self.vessels[index].controller
        return self.controller if override is None else self.controller.for_vessel(override)

    def log_path(self, run_id: str) -> Path:
        return self.log.format(self.name, run_id, self.seed)

    def to_yaml(self) -> str:
        """The fully resolved scenario (extends, overrides and defaults applied) as YAML that
        `load_scenario` reads back to an equal Scenario: a log carries it to reproduce its run."""
        data = self.model_dump(mode="json")
        data["graph"] = {key: value for key, value in data["graph"].items() if value is not None}
        defaults = self.fleet_defaults.controller
        if defaults is None:
            # no vessel has settings of its own unless it says so: leave the key out, so that the
            # resolved scenario (and the case id hashed from it) stays what it was before the key
            for section in (data["fleet_defaults"], *data["vessels"]):
                if section["controller"] is None:
                    del section["controller"]
        else:
            data["fleet_defaults"]["controller"] = _as_validated(self.controller.for_vessel(defaults), defaults)
        for index, vessel in enumerate(self.vessels):
            if vessel.controller is not None:
                data["vessels"][index]["controller"] = _as_validated(self.controller_of(index), vessel.controller)
        header = (
            f"# Scenario {self.name!r}, fully resolved: extends, overrides and every default\n"
            "# applied. FMU file paths are absolute.\n"
        )
        return header + dump_yaml(data)
