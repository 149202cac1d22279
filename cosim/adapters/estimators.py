"""Velocity estimators for an FMU that gives its pose but not its velocities.

Both work on the canonical inertial pose (x, y, psi, the heading already continuous), one axis
at a time, and give the pose rates (x_dot, y_dot, psi_dot): velocities over ground, since they
differentiate positions. They are deterministic (no noise is drawn anywhere) and run once per
macro step on plain floats.

Kalman filter (``kalman``), per axis, state (p, p_dot), a constant-velocity model driven by white
acceleration of spectral density q, measuring p with variance sigma^2; over a step h:

    predict  p <- p + h p_dot,  P <- F P F^T + q [[h^3/3, h^2/2], [h^2/2, h]],  F = [[1, h], [0, 1]]
    update   S = P00 + sigma^2,  K = (P00, P10) / S,  (p, p_dot) <- (p, p_dot) + K (z - p),  P <- (I - K H) P

started at the first reading with the given rate and P = diag(sigma^2, 0).

Finite differences with a first-order filter (``difference``), per axis:

    d = (z_k - z_{k-1}) / h,   p_dot <- a p_dot + (1 - a) d,   a = exp(-h / T)

the exact discretisation of T p_dot' + p_dot = d with d held over the step; T = 0 gives the raw
difference (the mean rate over the last step).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class KalmanSettings:
    """Process noise: acceleration spectral densities (m^2/s^3 for x and y, rad^2/s^3 for psi);
    measurement noise: standard deviations of the pose reading (m, rad)."""

    position_process: float
    heading_process: float
    position_measurement: float
    heading_measurement: float


@dataclass(frozen=True)
class DifferenceSettings:
    time_constant: float  # s; 0: the raw difference


class PoseRateEstimator(Protocol):
    def update(self, h: float, pose: Sequence[float]) -> tuple[float, float, float]:
        """The pose rates (x_dot, y_dot, psi_dot) after reading ``pose`` at the end of a step h."""
        ...


class _Axis:
    """One axis of the constant-velocity Kalman filter, on plain floats."""

    __slots__ = ("p", "p00", "p01", "p11", "q", "r2", "v")

    def __init__(self, position: float, rate: float, q: float, sigma: float) -> None:
        self.p, self.v = position, rate
        self.q, self.r2 = q, sigma * sigma
        self.p00, self.p01, self.p11 = self.r2, 0.0, 0.0

    def update(self, h: float, z: float) -> float:
        q = self.q
        p01 = self.p01 + h * self.p11
        p00 = self.p00 + h * (self.p01 + p01) + q * h * h * h / 3.0
        p01 += q * h * h / 2.0
        p11 = self.p11 + q * h
        p = self.p + h * self.v
        s = p00 + self.r2
        k0, k1 = p00 / s, p01 / s
        innovation = z - p
        self.p = p + k0 * innovation
        self.v += k1 * innovation
        self.p00, self.p01, self.p11 = (1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01
        return self.v


class KalmanPoseRates:
    """Independent constant-velocity Kalman filters on x, y and psi."""

    def __init__(self, settings: KalmanSettings, pose: Sequence[float], rates: Sequence[float]) -> None:
        s = settings
        x, y, psi = pose
        self._x = _Axis(x, rates[0], s.position_process, s.position_measurement)
        self._y = _Axis(y, rates[1], s.position_process, s.position_measurement)
        self._psi = _Axis(psi, rates[2], s.heading_process, s.heading_measurement)

    def update(self, h: float, pose: Sequence[float]) -> tuple[float, float, float]:
        return self._x.update(h, pose[0]), self._y.update(h, pose[1]), self._psi.update(h, pose[2])


class DifferencePoseRates:
    """Backward differences of the pose, each through a first-order low-pass filter."""

    def __init__(self, settings: DifferenceSettings, pose: Sequence[float], rates: Sequence[float]) -> None:
        self._time_constant = settings.time_constant
        self._last = list(pose)
        self._rates = list(rates)
        self._h = math.nan
        self._a = 0.0

    def update(self, h: float, pose: Sequence[float]) -> tuple[float, float, float]:
        if h != self._h:
            self._h = h
            self._a = math.exp(-h / self._time_constant) if self._time_constant > 0.0 else 0.0
        a, last, rates = self._a, self._last, self._rates
        for i in range(3):
            rates[i] = a * rates[i] + (1.0 - a) * (pose[i] - last[i]) / h
            last[i] = pose[i]
        return rates[0], rates[1], rates[2]


def pose_rate_estimator(
    settings: KalmanSettings | DifferenceSettings, pose: Sequence[float], rates: Sequence[float]
) -> PoseRateEstimator:
    """An estimator started at ``pose`` with pose rates ``rates``."""
    if isinstance(settings, KalmanSettings):
        return KalmanPoseRates(settings, pose, rates)
    return DifferencePoseRates(settings, pose, rates)
