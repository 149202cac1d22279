"""The map from a plant's ports (the names its user works in) onto an FMU's own variable names.

A scenario names which FMU variable carries each canonical vessel port, with a linear change of
units, so a third-party FMU swaps in by configuration alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType


@dataclass(frozen=True)
class PortBinding:
    """One canonical port carried by one FMU variable.

    Inputs: ``fmu_value = scale * canonical + offset``.
    Outputs: ``canonical = scale * fmu_value + offset``.
    """

    variable: str
    scale: float = 1.0
    offset: float = 0.0

    @property
    def is_identity(self) -> bool:
        return self.scale == 1.0 and self.offset == 0.0


def _frozen(bindings: Mapping[str, PortBinding]) -> Mapping[str, PortBinding]:
    return MappingProxyType(dict(bindings))


@dataclass(frozen=True)
class PortMap:
    """Canonical port name -> PortBinding, for inputs and for outputs."""

    inputs: Mapping[str, PortBinding] = field(default_factory=dict)
    outputs: Mapping[str, PortBinding] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # read-only copies: a PortMap is shared between plants and must not change under them
        object.__setattr__(self, "inputs", _frozen(self.inputs))
        object.__setattr__(self, "outputs", _frozen(self.outputs))

    @classmethod
    def identity(cls, inputs: Sequence[str], outputs: Sequence[str]) -> PortMap:
        """Each canonical port carried by the FMU variable of the same name, unscaled."""
        return cls(
            inputs={name: PortBinding(name) for name in inputs},
            outputs={name: PortBinding(name) for name in outputs},
        )
