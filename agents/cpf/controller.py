"""The paper's CPF law packaged as a `ControlLaw` an agent can host.

It keeps the controller state c between ticks, shares xi with the neighbours, and reports what
the paper's figures and the composite Lyapunov function need. The evaluation truth it may be
given (the plant's true current and damping) serves V3 in the log only; it never enters the law.

Every tick runs in plain floats from the plant's outputs to the record (see `CpfLaw.terms_held`).

Between exchanges (control sub-steps, `time.control_step` < `time.step`) the neighbours' xi_j
are those of the exchange at t_k, held; the law's coupling compares them with the vessel's own xi
at that same instant, carried forward by the own xi's progress since (`neighbour_xi_now`). The
coupling then never sees the fleet's common motion over the interval as disagreement: held as
received, xi_j lag by up to h, every vessel brakes by e_i / R_i deg_i xi_dot h / 2 on average,
and the formation falls behind the continuous-time law at a rate first order in h that no
control step removes (docs/cpf-law.md, "Discretisation").

Over lossy, delayed or slow links (the framework's link models) the law holds each neighbour's
last received xi_j with its age a ticks (`received_ages`) and carries it the same way from the
instant it was sent: by the own xi's progress since the own message of a ticks ago. A neighbour
not heard from yet is left out of the coupling sum (docs/cpf-law.md, "Links").

With `neighbour_data: predict` each message is (xi, xi_dot = gamma_dot / R), and the law uses
each neighbour's xi_j extrapolated by its own rate from the instant it was sent instead:
xi_j + xi_dot_j (t - s), s = t_k - a h the sending tick's time (`_predicted_xi`).

With `neighbour_data: event` the receiver predicts alike, and the sender runs that same
predictor on its own last message: it sends only when its xi departs from what its neighbours
predict by more than a threshold, or when a heartbeat is due (`EventTrigger`); otherwise
`message` returns nothing and the neighbours go on predicting from the last one.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence
from typing import ClassVar

from agents.cpf.law import CpfGains, CpfLaw, HeldPlant, Rates, lyapunov_V3
from agents.cpf.settings import CpfVesselSettings, EvaluationTruth, NeighbourData
from agents.paths import DesiredPath

CPF_RECORD_FIELDS = {
    "eta_d": 3,
    "z1": 3,
    "z2": 3,
    "gamma": 1,
    "gamma_dot": 1,
    "xi": 1,
    "zeta": 1,
    "mu": 1,
    "nu_c_hat": 2,
    "phi_hat": 4,
    "V3": 1,
}
CPF_MESSAGE_SIZE = 1  # xi (neighbour_data: hold)
CPF_PREDICT_MESSAGE_SIZE = 2  # xi, xi_dot (neighbour_data: predict or event)


class EventTrigger:
    """When a vessel sends under `neighbour_data: event`: its neighbours extrapolate the last
    message sent, (xi_s, xi_dot_s) of time t_s, to xi_s + xi_dot_s (t - t_s); the vessel sends
    at t when its own xi departs from that by more than `threshold`, when `heartbeat_ticks`
    ticks have passed since the last message sent, and always at its first. The decision uses
    nothing but the vessel's own state, so every transport sends the same messages."""

    def __init__(self, threshold: float, heartbeat_ticks: int) -> None:
        if not threshold >= 0.0 or heartbeat_ticks < 1:
            raise ValueError(f"event trigger needs threshold >= 0 and heartbeat >= 1 tick, got {threshold!r}, {heartbeat_ticks!r}")
        self.threshold = threshold
        self.heartbeat_ticks = heartbeat_ticks
        self._last: tuple[float, float, float] | None = None  # (t_s, xi_s, xi_dot_s) of the last message sent
        self._silent = 0  # ticks since it

    def fires(self, t: float, xi: float, xi_dot: float) -> bool:
        """Whether the message of the tick at time t is sent (called once per tick, in order)."""
        last = self._last
        self._silent += 1
        if last is not None and self._silent < self.heartbeat_ticks:
            t_s, xi_s, xi_dot_s = last
            if abs(xi - (xi_s + xi_dot_s * (t - t_s))) <= self.threshold:
                return False
        self._last = (t, xi, xi_dot)
        self._silent = 0
        return True


def cpf_message_size(settings: CpfVesselSettings) -> int:
    """Floats per message of a vessel with these settings."""
    return settings.message_size


class CpfController:
    record_fields = CPF_RECORD_FIELDS
    message_size = CPF_MESSAGE_SIZE
    #: Carry the held xi_j forward by the own xi's progress since the exchange (see the module
    #: docstring). False holds them as received: for comparison only (benchmarks/multirate.py).
    #: A class variable, so that the comparison switches it for every controller, compiled or not.
    carry_neighbours_forward: ClassVar[bool] = True

    def __init__(
        self,
        law: CpfLaw,
        c0: Sequence[float],
        truth: EvaluationTruth | None,
        neighbour_data: NeighbourData = "hold",
        trigger: EventTrigger | None = None,
    ) -> None:
        if neighbour_data not in ("hold", "predict", "event"):
            raise ValueError(f"neighbour_data must be 'hold', 'predict' or 'event', got {neighbour_data!r}")
        if (neighbour_data == "event") != (trigger is not None):
            raise ValueError("neighbour_data 'event' needs its trigger, and only it")
        self.law = law
        self._predict = neighbour_data != "hold"
        self._trigger = trigger
        if self._predict:
            self.message_size = CPF_PREDICT_MESSAGE_SIZE
        self._exchange_times = array("d")  # predict: t of each tick's exchange (first control after a message)
        self._new_exchange = False
        self._c = [float(value) for value in c0]
        # The truth V3 compares the estimates with, in one tuple: (u_c, v_c, phi_u (4)).
        self._truth_values = None if truth is None else (*truth.current, *truth.phi_u)
        # What `control` saw, for `advance`: the held plant sample, the neighbours' xi_j, c_dot.
        self._held: tuple[HeldPlant, list[float], Rates] | None = None
        self._xi_sent: float | None = None  # own xi of the last message: the exchange's instant
        self._xi_history = array("d")  # own xi of every message, one per tick (for aged xi_j)
        self._ages: list[int] | None = None  # ages of the neighbour messages, in runs with links
        self._M = tuple(tuple(row) for row in law.model.M.tolist())
        self._Sigma = tuple(law.gains.Sigma.tolist())
        self._Gamma = tuple(law.gains.Gamma.tolist())

    @property
    def c(self) -> tuple[float, ...]:
        """The controller state: gamma, gamma_dot, nu_c_hat (2), phi_hat (4)."""
        return tuple(self._c)

    def message(self, t: float) -> tuple[float, ...]:
        """(xi,), or (xi, xi_dot) with predict and event; with event, () when not sent."""
        xi = self._c[0] / self.law.R
        self._xi_sent = xi
        self._xi_history.append(xi)
        if not self._predict:
            return (xi,)
        self._new_exchange = True
        xi_dot = self._c[1] / self.law.R
        if self._trigger is not None and not self._trigger.fires(t, xi, xi_dot):
            return ()
        return (xi, xi_dot)

    def received_ages(self, ages: Sequence[int]) -> None:
        """The age in ticks of each neighbour message `control` gets this tick (links)."""
        self._ages = list(ages)

    def neighbour_xi_now(self, neighbour_messages: Sequence[Sequence[float]]) -> list[float]:
        """The neighbours' xi_j of the last exchange, each moved on by as much as the own xi
        has moved since that exchange's message (nothing at the exchange itself: exactly the
        values received, so a run without control sub-steps is the single-rate one to the bit)."""
        received = [m[0] for m in neighbour_messages]
        if self._xi_sent is None or not self.carry_neighbours_forward:
            return received
        if self._ages is not None:
            return self._aged_xi_now(received, self._ages)
        progress = self._c[0] / self.law.R - self._xi_sent
        if progress == 0.0:
            return received
        return [xi_j + progress for xi_j in received]

    def _aged_xi_now(self, received: list[float], ages: Sequence[int]) -> list[float]:
        """xi_j sent a ticks ago, moved on by the own xi's progress since the own message of
        that tick: xi_j + (xi_i(now) - xi_i(t_k - a h)); exactly xi_j at the exchange when a = 0."""
        if len(ages) != len(received):
            raise ValueError(f"{len(received)} neighbour messages but {len(ages)} ages")
        xi_now = self._c[0] / self.law.R
        history = self._xi_history
        last = len(history) - 1
        return [xi_j + (xi_now - history[max(0, last - age)]) for xi_j, age in zip(received, ages)]

    def _predicted_xi(self, neighbour_messages: Sequence[Sequence[float]], t: float) -> list[float]:
        """Each neighbour's (xi_j, xi_dot_j) of the tick it was sent, a ticks ago (0 without
        links), extrapolated to t: xi_j + xi_dot_j (t - t_{k-a}), t_{k-a} the own exchange time
        of that tick; exactly xi_j at the exchange when a = 0."""
        times = self._exchange_times
        if not times:
            return [m[0] for m in neighbour_messages]
        ages = self._ages if self._ages is not None else [0] * len(neighbour_messages)
        if len(ages) != len(neighbour_messages):
            raise ValueError(f"{len(neighbour_messages)} neighbour messages but {len(ages)} ages")
        last = len(times) - 1
        return [m[0] + m[1] * (t - times[max(0, last - age)]) for m, age in zip(neighbour_messages, ages)]

    def control(
        self, t: float, outputs: Sequence[float], neighbour_messages: Sequence[Sequence[float]]
    ) -> tuple[tuple[float, float, float], list[float]]:
        law, c = self.law, self._c
        x, y, psi, u, v, r = outputs  # the canonical VESSEL_OUTPUTS: eta then nu_r
        held = law.hold(x, y, psi, u, v, r)
        if self._predict:
            if self._new_exchange:  # the tick's first control: its time is the exchange's
                self._exchange_times.append(t)
                self._new_exchange = False
            neighbour_xi = self._predicted_xi(neighbour_messages, t)
        else:
            neighbour_xi = self.neighbour_xi_now(neighbour_messages)
        q = law.terms_held(held, c, neighbour_xi)
        self._held = (held, neighbour_xi, q.c_dot)
        # In CPF_RECORD_FIELDS order: eta_d, z1, z2, gamma, gamma_dot, xi, zeta, mu, nu_c_hat, phi_hat, V3.
        record = [*q.eta_d, *q.z1, *q.z2, c[0], c[1], q.xi, q.zeta, q.mu, *c[2:], self._V3(q.z1, q.z2)]
        return q.tau, record

    def _V3(self, z1: Sequence[float], z2: Sequence[float]) -> float:
        truth = self._truth_values
        if truth is None:
            return math.nan
        c = self._c
        uc, vc, p1, p2, p3, p4 = truth
        return lyapunov_V3(
            z1, z2, self._M,
            (uc - c[2], vc - c[3]), (p1 - c[4], p2 - c[5], p3 - c[6], p4 - c[7]),
            self._Sigma, self._Gamma,
        )

    def advance(self, h: float) -> None:
        if self._held is None:
            raise RuntimeError("advance() before control(): nothing to hold over the step")
        held, neighbour_xi, c_dot = self._held
        self._c = self.law.integrate(held, self._c, c_dot, neighbour_xi, h)
        self._held = None


def build_cpf_controller(settings: CpfVesselSettings, path: DesiredPath) -> CpfController:
    """One vessel's CPF controller from its resolved settings and its desired path."""
    s = settings
    gains = CpfGains(K1=s.K1, K2=s.K2, Sigma=s.Sigma, Gamma=s.Gamma, e=s.e, b=s.b, d=s.d, v_L=s.v_L)
    law = CpfLaw(path, s.R, gains, s.model)
    c0 = (s.gamma0, s.gamma_dot0, *s.nu_c_hat0, *s.phi_hat0)
    trigger = EventTrigger(s.event_threshold, s.heartbeat_ticks) if s.neighbour_data == "event" else None
    return CpfController(law, c0, s.truth, s.neighbour_data, trigger)
