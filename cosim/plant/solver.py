"""How a model-exchange FMU is integrated over a macro step (co-simulation FMUs ignore it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from cosim.errors import ConfigError

SolverMethod = Literal["rk4", "cvode"]


@dataclass(frozen=True)
class SolverSettings:
    """Integrator choice for model exchange.

    ``rk4``: fixed step, ``substeps`` per macro step, deterministic (the default).
    ``cvode``: fmpy's CVode (BDF) with relative tolerance ``rtol``.
    ``event_tolerance``: width in seconds to which a state event's time is located.
    """

    method: SolverMethod = "rk4"
    substeps: int = 1
    rtol: float = 1e-8
    event_tolerance: float = 1e-12

    def __post_init__(self) -> None:
        if self.method not in ("rk4", "cvode"):
            raise ConfigError(f"solver method: expected 'rk4' or 'cvode', got {self.method!r}")
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise ConfigError(f"solver substeps: expected an integer >= 1, got {self.substeps!r}")
        if not self.rtol > 0.0:
            raise ConfigError(f"solver rtol: expected a positive number, got {self.rtol!r}")
        if not self.event_tolerance > 0.0:
            raise ConfigError(
                f"solver event_tolerance: expected a positive number, got {self.event_tolerance!r}"
            )
