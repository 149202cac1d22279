"""Building blocks of the scenario schema: a strict base model and the value types it uses.

Validators here raise `PydanticCustomError`s of three kinds that `cosim.config.messages`
turns into one-line messages:

- ``cosim_expected``: "expected <what>, got <the input>";
- ``cosim_located``: a finished message, placed at a key path below the failing value
  (``at``), so a model-level check can point at the exact key it is about;
- ``cosim_unknown_key``: an unknown key, with the nearest valid names.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping
from typing import Annotated, Any

from pydantic import AllowInfNan, BaseModel, BeforeValidator, ConfigDict, Field, Strict, model_validator
from pydantic_core import PydanticCustomError

KeyPath = tuple[str | int, ...]


def expected(what: str) -> PydanticCustomError:
    return PydanticCustomError("cosim_expected", "expected {what}", {"what": what})


def located(message: str, at: KeyPath = ()) -> PydanticCustomError:
    return PydanticCustomError("cosim_located", "{message}", {"message": message, "at": at})


def suggestion(word: str, choices: Iterable[str]) -> str:
    """" (did you mean 'x'?)" for the closest choice, or "" when nothing is close."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_key(key: object, valid: Iterable[str]) -> PydanticCustomError:
    valid = list(valid)
    hint = suggestion(key, valid) if isinstance(key, str) else ""
    if not hint:
        hint = " (valid keys: " + ", ".join(valid) + ")"
    return PydanticCustomError(
        "cosim_unknown_key", "{message}", {"message": "unknown key" + hint, "key": key}
    )


def model_for_type(
    value: Any, types: Mapping[str, Any], what: str, default: str | None = None, key: str = "type"
) -> Any:
    """The model (or entry) of `types` that a typed section's `type` key (or `key`) names: the
    one chooser of every section that is a union of models (paths, controllers, estimators,
    loss models), so each gets the same one-line errors. `default` is the type of a section
    that leaves the key out."""
    if not isinstance(value, Mapping):
        raise expected(what)
    choices = ", ".join(repr(name) for name in types)
    if key not in value and default is None:
        raise located(f"required key is missing: one of {choices}", (key,))
    kind = value.get(key, default)
    chosen = types.get(kind) if isinstance(kind, str) else None
    if chosen is None:
        hint = suggestion(kind, types) if isinstance(kind, str) else ""
        raise located(f"expected one of {choices}, got {kind!r}{hint}", (key,))
    return chosen


class StrictModel(BaseModel):
    """Immutable, no extra keys; an unknown key is reported with the closest valid name."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @classmethod
    def _normalise_input(cls, data: Any) -> Any:
        """Hook for a model to accept a shorthand (e.g. a bare string) before validation."""
        return data

    @model_validator(mode="before")
    @classmethod
    def _reject_unknown_keys(cls, data: Any) -> Any:
        data = cls._normalise_input(data)
        if isinstance(data, Mapping):
            for key in data:
                if key not in cls.model_fields:
                    raise unknown_key(key, cls.model_fields)
        return data


def is_number(value: object) -> bool:
    """A finite int or float that is not a bool (YAML's true/false are not numbers)."""
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


Number = Annotated[float, Strict(), AllowInfNan(False)]
PositiveNumber = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0)]
NonNegativeNumber = Annotated[float, Strict(), AllowInfNan(False), Field(ge=0)]
PositiveInt = Annotated[int, Strict(), Field(ge=1)]
NonNegativeInt = Annotated[int, Strict(), Field(ge=0)]
Flag = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]


def _numbers(value: object, count: int, what: str, test=lambda x: True) -> object:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != count
        or not all(is_number(x) and test(x) for x in value)
    ):
        raise expected(what)
    return value


def _point(value: object) -> object:
    return _numbers(value, 2, "a point [x, y] (a list of 2 numbers)")


Point = Annotated[tuple[Number, Number], BeforeValidator(_point)]


def fixed_list(count: int, what: str, test=lambda x: True):
    """A tuple of `count` numbers each passing `test`, described as `what` in errors."""
    return Annotated[
        tuple[(Number,) * count],
        BeforeValidator(lambda value: _numbers(value, count, what, test)),
    ]


def _positive_scalar_or_3(value: object) -> object:
    if is_number(value) and value > 0:
        return value
    return _numbers(value, 3, "a positive number or a list of 3", lambda x: x > 0)


#: A diagonal gain: c means c * I3, a list gives the diagonal.
Diagonal3 = Annotated[Number | tuple[Number, Number, Number], BeforeValidator(_positive_scalar_or_3)]


def _positive_scalar_or_list(value: object) -> object:
    if is_number(value) and value > 0:
        return value
    if isinstance(value, (list, tuple)) and value and all(is_number(x) and x > 0 for x in value):
        return value
    raise expected("a positive number or a list of positive numbers, one per vessel")


#: A per-vessel gain: one value for every vessel, or one per vessel (length checked by the fleet).
PerVessel = Annotated[Number | tuple[Number, ...], BeforeValidator(_positive_scalar_or_list)]


def pattern_text(pattern: str, what: str):
    """A string matching `pattern` in full, described as `what` in errors."""
    compiled = re.compile(pattern)

    def check(value: object) -> object:
        if not isinstance(value, str) or not compiled.fullmatch(value):
            raise expected(what)
        return value

    return Annotated[str, BeforeValidator(check)]


ScenarioName = pattern_text(r"[a-z0-9_-]+", "a name of lowercase letters, digits, '_' and '-'")
VesselId = pattern_text(
    r"[A-Za-z0-9_]+", "a vessel id of letters, digits and '_' (it becomes part of Zenoh keys)"
)
VariableName = pattern_text(r"\S(?:.*\S)?", "an FMU variable name")
