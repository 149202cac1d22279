"""The `controller` section: a registry of controller kinds, chosen by its `type` key.

A new controller plugs in by subclassing `ControllerSpec` with a ``type: Literal["name"]``
field and decorating the class with `register_controller`; scenarios then accept
``controller: {type: name, ...}``. The spec checks what it needs of the fleet (gain counts,
graph properties) and hands each vessel its own resolved settings.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import SerializeAsAny, WrapValidator

from cosim.config.fields import StrictModel, expected, located, suggestion

if TYPE_CHECKING:
    from cosim.config.scenario import Scenario

DEFAULT_CONTROLLER = "cpf"


class ControllerSpec(StrictModel):
    type: str

    @abstractmethod
    def check_fleet(self, scenario: Scenario) -> None:
        """Raise `located(message, at)` (at: a key path from the scenario's root) when the
        fleet or graph cannot work with this controller."""

    @abstractmethod
    def vessel_settings(self, scenario: Scenario, index: int) -> Any:
        """Everything vessel `index`'s controller needs, resolved to plain numbers."""


_REGISTRY: dict[str, type[ControllerSpec]] = {}


def register_controller(spec: type[ControllerSpec]) -> type[ControllerSpec]:
    """Class decorator: make `spec` selectable as ``controller: {type: <its type>}``."""
    name = spec.model_fields["type"].default
    if not isinstance(name, str) or not name:
        raise TypeError(f"{spec.__name__} needs a default `type` naming the controller")
    if name in _REGISTRY and _REGISTRY[name] is not spec:
        raise ValueError(f"controller type {name!r} is already registered by {_REGISTRY[name].__name__}")
    _REGISTRY[name] = spec
    return spec


def controller_types() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def _choose_controller_model(value: Any, handler: Any) -> ControllerSpec:
    if isinstance(value, ControllerSpec):
        return value
    if not isinstance(value, dict):
        raise expected("a mapping of controller settings")
    kind = value.get("type", DEFAULT_CONTROLLER)
    model = _REGISTRY.get(kind) if isinstance(kind, str) else None
    if model is None:
        choices = ", ".join(repr(name) for name in _REGISTRY)
        hint = suggestion(kind, _REGISTRY) if isinstance(kind, str) else ""
        raise located(f"expected one of {choices}, got {kind!r}{hint}", ("type",))
    return model.model_validate(value)


ControllerField = Annotated[SerializeAsAny[ControllerSpec], WrapValidator(_choose_controller_model)]


def default_controller() -> ControllerSpec:
    return _REGISTRY[DEFAULT_CONTROLLER]()
