"""How a model-exchange FMU is integrated over a macro step (co-simulation FMUs ignore it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from cosim.errors import ConfigError

SolverMethod = Literal["rk4", "cvode"]

#: Default absolute tolerance relative to ``rtol``. fmpy's own choice (atol = rtol) lets the
#: absolute part govern wherever a state passes through zero, and on the Van der Pol test FMU
#: CVode is then 2.7e-6 off a tight reference at rtol 1e-8 and h = 0.1; with atol = rtol / 100
#: it is 5e-7 (and 1.3e-7 at h = 0.01).
ATOL_PER_RTOL = 0.01


@dataclass(frozen=True)
class SolverSettings:
    """Integrator choice for model exchange.

    ``rk4``: fixed step, ``substeps`` per macro step, deterministic (the default).
    ``cvode``: fmpy's CVode (BDF) with relative tolerance ``rtol`` and, per state, absolute
    tolerance ``atol`` times the state's nominal value; ``atol`` defaults to ``rtol / 100``
    (see ``cosim.plant.me_cvode`` for why not ``rtol`` itself).
    ``event_tolerance``: width in seconds to which a state event's time is located.
    """

    method: SolverMethod = "rk4"
    substeps: int = 1
    rtol: float = 1e-8
    atol: float | None = None
    event_tolerance: float = 1e-12

    def __post_init__(self) -> None:
        if self.method not in ("rk4", "cvode"):
            raise ConfigError(f"solver method: expected 'rk4' or 'cvode', got {self.method!r}")
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise ConfigError(f"solver substeps: expected an integer >= 1, got {self.substeps!r}")
        if not self.rtol > 0.0:
            raise ConfigError(f"solver rtol: expected a positive number, got {self.rtol!r}")
        if self.atol is not None and not self.atol > 0.0:
            raise ConfigError(f"solver atol: expected a positive number, got {self.atol!r}")
        if not self.event_tolerance > 0.0:
            raise ConfigError(
                f"solver event_tolerance: expected a positive number, got {self.event_tolerance!r}"
            )

    @property
    def absolute_tolerance(self) -> float:
        """Absolute tolerance per unit of a state's nominal value."""
        return self.atol if self.atol is not None else self.rtol * ATOL_PER_RTOL
