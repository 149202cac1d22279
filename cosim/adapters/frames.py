"""World frames an FMU may speak, and the exact maps between them and the canonical frame.

The canonical frame (the paper's x-y convention, what every control law sees) is read as
east-north-up: x east, y north, z up; the heading psi is measured from x towards y, i.e.
counter-clockwise seen from above; the body frame is x forward, y to port, z up, so a positive
sway v or sway force tau_v points to port and a positive yaw rate r or yaw moment tau_r turns
the bow to port.

An FMU's frame is a 2-D orthogonal map A of the horizontal axes, p_fmu = A p, and a heading
offset psi_0. With s = det A = +-1 (s = -1: the FMU's heading turns the other way),

    position       p_fmu = A p                       p = A^T p_fmu
    heading        psi_fmu = psi_0 + s psi           psi = s (psi_fmu - psi_0)
    body velocity  (u, v, r)_fmu = (u, s v, s r)     (the same map back: s = 1/s)
    body force     (tau_u, tau_v, tau_r)_fmu = (tau_u, s tau_v, s tau_r)
    inertial force F_fmu = A J2(psi) (tau_u, tau_v), moment s tau_r
    a current      nu_c,fmu = A nu_c

where J2(psi) is the 2-D rotation of eq. 5. Two frames are known:

- ``paper``: A = I, psi_0 = 0 (the canonical frame itself);
- ``ned``: x north, y east, heading clockwise from north seen from above, body y to starboard,
  z down: A = [[0, 1], [1, 0]] (north = y, east = x), psi_0 = pi/2, s = -1, so
  psi_ned = pi/2 - psi, v_ned = -v, r_ned = -r, tau_v,ned = -tau_v, tau_r,ned = -tau_r.

The NED map is a proper rotation in 3-D (a half turn about the horizontal axis half-way between
north and east takes east-north-up onto north-east-down, and a half turn about the bow takes
forward-port-up onto forward-starboard-down); seen in the horizontal plane alone it is a
reflection, which is why the heading's sense, v, r, tau_v and tau_r change sign together. The
dynamics of eq. 5 are invariant under that reflection (X is even in (v, r), Y and N are odd), so
a vessel behaves the same in either frame and the paper's parameters mean the same in both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Frame:
    """An FMU's world frame: p_fmu = A p (A = ((a11, a12), (a21, a22)), orthogonal), psi_fmu = psi_0 + s psi."""

    name: str
    axes: tuple[tuple[float, float], tuple[float, float]]
    heading_offset: float

    def __post_init__(self) -> None:
        (a, b), (c, d) = self.axes
        if abs(a * a + c * c - 1.0) > 1e-12 or abs(b * b + d * d - 1.0) > 1e-12 or abs(a * b + c * d) > 1e-12:
            raise ValueError(f"frame {self.name!r}: axes {self.axes} are not orthogonal")

    @property
    def sense(self) -> float:
        """det A: +1 when the FMU's heading turns as the canonical one, -1 when it turns the other way."""
        (a, b), (c, d) = self.axes
        return 1.0 if a * d - b * c > 0.0 else -1.0

    @property
    def is_canonical(self) -> bool:
        return self.axes == ((1.0, 0.0), (0.0, 1.0)) and self.heading_offset == 0.0

    # -- canonical -> FMU -----------------------------------------------------------------

    def vector_to_fmu(self, x: float, y: float) -> tuple[float, float]:
        (a, b), (c, d) = self.axes
        return a * x + b * y, c * x + d * y

    def heading_to_fmu(self, psi: float) -> float:
        return self.heading_offset + self.sense * psi

    # -- FMU -> canonical -----------------------------------------------------------------

    def vector_from_fmu(self, x: float, y: float) -> tuple[float, float]:
        (a, b), (c, d) = self.axes
        return a * x + c * y, b * x + d * y

    def heading_from_fmu(self, psi_fmu: float) -> float:
        return self.sense * (psi_fmu - self.heading_offset)


PAPER = Frame("paper", ((1.0, 0.0), (0.0, 1.0)), 0.0)
NED = Frame("ned", ((0.0, 1.0), (1.0, 0.0)), math.pi / 2.0)
FRAMES: dict[str, Frame] = {frame.name: frame for frame in (PAPER, NED)}

#: FMU angle unit -> factor to rad.
ANGLE_UNITS: dict[str, float] = {"rad": 1.0, "deg": math.pi / 180.0}


def continuous(psi: float, previous: float) -> float:
    """The angle equal to ``psi`` modulo 2 pi that is nearest to ``previous``: a heading read as
    a wrapped angle (0..360 degrees, say) made continuous again, as eq. 5 integrates it. It
    assumes the vessel turns less than half a turn between two readings."""
    return previous + math.remainder(psi - previous, TWO_PI)
