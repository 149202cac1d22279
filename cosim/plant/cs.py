"""Co-simulation FMUs: one doStep per macro step; the FMU integrates internally.

The plant hands over the step as its two ends, both on the caller's grid (tick * h, see
Plant.step), and doStep gets t0 and t1 - t0: for 0 <= t0 <= t1 <= 2 t0 (every step after the
first, and the first from t0 = 0) that difference is exact in floating point, so the end the FMU
computes itself, t0 + (t1 - t0), is t1 to the bit, the next communication point it will be
asked for. Passing h instead would let the FMU's clock drift an ulp off the caller's, and step
an ulp past a stop time N h declared at initialisation (a strict slave refuses that step).
"""

from __future__ import annotations

from cosim.plant.fmi_access import FmiAccess


class CsStepper:
    """Steps a co-simulation FMU with doStep over the whole macro step."""

    def __init__(self, access: FmiAccess) -> None:
        self.access = access

    def advance(self, t0: float, t1: float) -> None:
        self.access.do_step(t0, t1 - t0)
