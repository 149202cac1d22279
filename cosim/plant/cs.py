"""Co-simulation FMUs: one doStep per macro step; the FMU integrates internally."""

from __future__ import annotations

from cosim.plant.fmi_access import FmiAccess


class CsStepper:
    """Steps a co-simulation FMU with doStep over the whole macro step."""

    def __init__(self, access: FmiAccess) -> None:
        self.access = access

    def advance(self, t0: float, t1: float) -> None:
        self.access.do_step(t0, t1 - t0)
