"""The batch file's schema: a base scenario, overrides for every case, and sweep axes.

An axis is a dotted scenario key (the same keys as `--set`, e.g. ``current.speed`` or
``vessels.0.R``) or the special key ``base``, whose values are scenario files: that is how
a sweep changes what overrides cannot reach in one value, such as the size of the fleet.
Errors use the scenario schema's building blocks, so they read the same way.
"""

from __future__ import annotations

import math
import re
import string
from collections.abc import Mapping
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from cosim.config.fields import (
    NonNegativeInt,
    PositiveInt,
    ScenarioName,
    StrictModel,
    Text,
    expected,
    fixed_list,
    located,
)
from cosim.config.messages import show

#: The axis whose values are scenario files (relative to the batch file) instead of overrides.
BASE_AXIS = "base"
_SCENARIO_KEY = re.compile(r"[^\s=.]+(?:\.[^\s=.]+)*")
_AXIS_KEY_TEXT = "'base' or a dotted scenario key like controller.gains.E"
OUTPUT_PLACEHOLDERS = ("name",)


def _check_key(key: object, what: str, allow_base: bool) -> None:
    if not isinstance(key, str) or not _SCENARIO_KEY.fullmatch(key) or (key == BASE_AXIS and not allow_base):
        raise located(f"expected {what}, got {show(key)}", (key,) if isinstance(key, str) else ())


def _check_base_values(key: str, values: Any) -> None:
    """Values of the base axis are scenario file names."""
    for index, value in enumerate(values):
        if not isinstance(value, str) or not value.strip():
            raise located(f"expected a scenario file name, got {show(value)}", (key, index))


def _axis_lists(value: object) -> object:
    """{axis key: non-empty list of values}, as grid and zip state them."""
    if not isinstance(value, Mapping) or not value:
        raise expected("a mapping of axis keys to lists of values")
    for key, values in value.items():
        _check_key(key, f"an axis key: {_AXIS_KEY_TEXT}", allow_base=True)
        if not isinstance(values, list) or not values:
            raise located(f"expected a non-empty list of values, got {show(values)}", (key,))
        if key == BASE_AXIS:
            _check_base_values(key, values)
    return value


AxisLists = Annotated[dict[str, Any], BeforeValidator(_axis_lists)]


def _overrides_mapping(value: object) -> object:
    if not isinstance(value, Mapping):
        raise expected("a mapping of dotted scenario keys to values, e.g. {time.duration: 300}")
    for key in value:
        _check_key(key, "a dotted scenario key like time.duration", allow_base=False)
    return value


class Distribution(StrictModel):
    """How one random axis is drawn: exactly one of the three keys."""

    uniform: fixed_list(2, "a range [low, high] (2 numbers)") | None = None
    loguniform: fixed_list(2, "a range [low, high] (2 numbers > 0)") | None = None
    choice: list[Any] | None = None

    @model_validator(mode="after")
    def _exactly_one_and_ordered(self) -> Distribution:
        given = [name for name in ("uniform", "loguniform", "choice") if getattr(self, name) is not None]
        if len(given) != 1:
            raise located("give exactly one of 'uniform', 'loguniform' or 'choice'")
        low_high = self.uniform or self.loguniform
        if low_high is not None and not low_high[0] < low_high[1]:
            raise located(f"expected low < high, got {show(list(low_high))}", (given[0],))
        if self.loguniform is not None and self.loguniform[0] <= 0:
            raise located(f"expected low > 0, got {show(list(self.loguniform))}", ("loguniform",))
        if self.choice is not None and not self.choice:
            raise located("expected a non-empty list of values, got []", ("choice",))
        return self

    def draw(self, rng: np.random.Generator, count: int) -> list[Any]:
        """`count` values as plain Python objects (floats, or the listed choices)."""
        if self.uniform is not None:
            return [float(x) for x in rng.uniform(*self.uniform, size=count)]
        if self.loguniform is not None:
            low, high = (math.log(bound) for bound in self.loguniform)
            return [float(x) for x in np.exp(rng.uniform(low, high, size=count))]
        return [self.choice[int(i)] for i in rng.integers(len(self.choice), size=count)]


def _random_axes(value: object) -> object:
    if not isinstance(value, Mapping) or not value:
        raise expected("a mapping of axis keys to distributions, e.g. {controller.gains.E: {uniform: [0.01, 1]}}")
    for key, distribution in value.items():
        _check_key(key, f"an axis key: {_AXIS_KEY_TEXT}", allow_base=True)
        if key == BASE_AXIS and not (isinstance(distribution, Mapping) and set(distribution) == {"choice"}):
            raise located("expected {choice: [scenario files]} for the base axis", (key,))
        if key == BASE_AXIS and isinstance(distribution["choice"], list):
            _check_base_values(key, distribution["choice"])
    return value


class RandomBlock(StrictModel):
    """`count` seeded draws; each axis has its own stream (from the seed and the axis key),
    so adding or removing an axis leaves the draws of the others unchanged."""

    count: PositiveInt
    seed: NonNegativeInt
    axes: Annotated[dict[str, Distribution], BeforeValidator(_random_axes)]


class Sweep(StrictModel):
    """The blocks present combine as a product: grid x zip x random."""

    grid: AxisLists | None = None
    zip: AxisLists | None = None
    random: RandomBlock | None = None

    @model_validator(mode="after")
    def _consistent(self) -> Sweep:
        if self.zip is not None:
            lengths = {key: len(values) for key, values in self.zip.items()}
            if len(set(lengths.values())) > 1:
                listed = ", ".join(f"{key}: {length}" for key, length in lengths.items())
                raise located(f"expected lists of one length, got {listed}", ("zip",))
        seen: dict[str, str] = {}
        for block, keys in (("grid", self.grid), ("zip", self.zip), ("random", self.random and self.random.axes)):
            for key in keys or ():
                if key in seen:
                    at = (block, key) if block != "random" else ("random", "axes", key)
                    raise located(f"axis already swept in sweep.{seen[key]}", at)
                seen[key] = block
        return self

    def axes(self) -> list[str]:
        """Every swept key, in the order grid, zip, random (as the file lists them)."""
        return [*(self.grid or {}), *(self.zip or {}), *(self.random.axes if self.random else {})]


def _output_pattern(value: object) -> object:
    allowed = ", ".join("{" + name + "}" for name in OUTPUT_PLACEHOLDERS)
    what = f"a folder name with the placeholder {allowed}"
    if not isinstance(value, str) or not value:
        raise expected(what)
    try:
        fields = [field for _, field, _, _ in string.Formatter().parse(value) if field is not None]
    except ValueError:
        raise expected(what) from None
    if any(field not in OUTPUT_PLACEHOLDERS for field in fields):
        raise expected(what)
    return value


class BatchSpec(StrictModel):
    name: ScenarioName
    description: Text = ""
    base: Text | None = None  # scenario file relative to the batch file; or sweep a base axis
    set: Annotated[dict[str, Any], BeforeValidator(_overrides_mapping)] = Field(default_factory=dict)
    sweep: Sweep = Field(default_factory=Sweep)
    output: Annotated[str, BeforeValidator(_output_pattern)] = "runs/batches/{name}"
    workers: PositiveInt | None = None  # null: every core of this machine

    @model_validator(mode="after")
    def _one_base(self) -> BatchSpec:
        swept = BASE_AXIS in self.sweep.axes()
        if self.base is None and not swept:
            raise located("required key is missing (or sweep a 'base' axis of scenario files)", ("base",))
        if self.base is not None and swept:
            raise located("give either 'base' or a 'base' sweep axis, not both", ("base",))
        if self.base is not None and not self.base.strip():
            raise located("expected a scenario file name, got ''", ("base",))
        return self

