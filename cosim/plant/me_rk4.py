"""Fixed-step classical Runge-Kutta (RK4) over a macro step of a model-exchange FMU.

Deterministic: the same state, inputs and step give the same bits. Two paths:

- plain (no event indicators, no pending time event): rk4_kernel's C sub-step, with one
  sub-step per macro step the whole macro step (inputs, sub-step, outputs) in one C call;
- with events: sub-steps are shortened to land exactly on time events; after each sub-step a
  domain change of an event indicator is located by re-integrating from the sub-step's start
  (see events.locate_state_event); step events come from completedIntegratorStep.

Both paths leave the FMU at the macro step's end in continuous-time mode.
"""

from __future__ import annotations

from collections.abc import Callable
from ctypes import c_double

from cosim.errors import FmuError
from cosim.plant._rk4 import EVENT
from cosim.plant.events import MAX_EVENTS_PER_STEP, crossed, handle_event, locate_state_event, termination
from cosim.plant.fmi_access import FmiAccess, RealBlock
from cosim.plant.rk4_kernel import plain_kernel, raise_failure
from cosim.plant.solver import SolverSettings


class Rk4Stepper:
    """Integrates the FMU with RK4, ``substeps`` equal sub-steps per macro step."""

    def __init__(
        self, access: FmiAccess, spec: SolverSettings, next_time_event: float | None,
        inputs: RealBlock, outputs: RealBlock,
    ) -> None:
        self.access = access
        self.substeps = spec.substeps
        self.event_tolerance = spec.event_tolerance
        self.next_time_event = next_time_event
        self._states = (c_double * access.nx)(*access.x)  # states at the FMU's current time
        self.z = list(access.z)  # event indicators there: the domains a crossing is judged from
        self._inputs, self._outputs = inputs, outputs
        self._kernel = plain_kernel(access, self._states, inputs, outputs)
        self._terminate = access.terminate_flag
        self._one_plain_substep = not access.nz and self.substeps == 1

    @property
    def x(self) -> list[float]:
        """The states at the FMU's current time; the C sub-step starts from them and moves them."""
        return self._states[:]

    @x.setter
    def x(self, states: list[float]) -> None:
        self._states[:] = states

    # -- stepping --------------------------------------------------------------------

    def external_event(self, in_event_mode: Callable[[], None]) -> None:
        """An event the plant causes at the FMU's current time: ``in_event_mode`` runs in event
        mode (it sets discrete inputs), then the event iteration."""
        self._event_at(in_event_mode)

    def step(self, t0: float, t1: float) -> None:
        """Set the inputs, integrate from ``t0`` (the FMU's current time) to ``t1``, get the
        outputs: where nothing can happen between them, in one C call."""
        due = self.next_time_event
        if self._one_plain_substep and (due is None or due > t1):
            result = self._kernel.step(t0, t1)
            if result:
                self._stopped(result, t1)
                self.access.read_reals(self._outputs)
        else:
            self.access.write_reals(self._inputs)
            self.advance(t0, t1)
            self.access.read_reals(self._outputs)

    def advance(self, t0: float, t1: float) -> None:
        """Integrate from ``t0`` (the FMU's current time) to ``t1`` with the inputs held."""
        due = self.next_time_event
        if (due is None or due > t1) and not self.access.nz:
            self._advance_plain(t0, t1)
        else:
            self._advance_with_events(t0, t1, 0, t0)

    def _grid(self, t0: float, t1: float, i: int) -> float:
        """End of sub-step ``i``: equal sub-steps, the last one ending exactly at ``t1``."""
        n = self.substeps
        return t1 if i == n - 1 else t0 + (i + 1) * ((t1 - t0) / n)

    def _advance_plain(self, t0: float, t1: float) -> None:
        substep = self._kernel.substep
        ta = t0
        for i in range(self.substeps):
            tb = self._grid(t0, t1, i)
            result = substep(ta, tb)
            ta = tb
            if result:
                self._stopped(result, tb)
                self._advance_with_events(t0, t1, i + 1, tb)
                return

    def _stopped(self, result: int, t: float) -> None:
        """The C sub-step ending at ``t`` stopped: an FMI call failed, or an event is due."""
        if result != EVENT:
            raise_failure(self.access, result)
        self._step_event(t)

    def _step_event(self, t: float) -> None:
        """completedIntegratorStep asked for event mode (or to terminate) at ``t``."""
        if self._terminate.value:
            raise termination(self.access, t)
        self._event_at()

    def _rk4(self, ta: float, x0: list[float], k1: list[float], tb: float) -> list[float]:
        """One RK4 step from (ta, x0) with k1 known, leaving the FMU at (tb, result)."""
        access = self.access
        db = access.dx
        h = tb - ta
        hh = 0.5 * h
        access.set_time(ta + hh)
        access.x[:] = [a + hh * k for a, k in zip(x0, k1)]
        access.write_states()
        access.read_derivatives()
        k2 = db[:]
        access.x[:] = [a + hh * k for a, k in zip(x0, k2)]
        access.write_states()
        access.read_derivatives()
        k3 = db[:]
        access.set_time(tb)
        access.x[:] = [a + h * k for a, k in zip(x0, k3)]
        access.write_states()
        access.read_derivatives()
        h6 = h / 6.0
        x1 = [a + h6 * (p + 2.0 * (q + r) + w) for a, p, q, r, w in zip(x0, k1, k2, k3, db)]
        access.x[:] = x1
        access.write_states()
        return x1

    def _advance_with_events(self, t0: float, t1: float, first: int, ta: float) -> None:
        """Sub-steps ``first``.. of the macro step [t0, t1], starting at ``ta``."""
        access = self.access
        x0 = self.x
        events = 0
        for i in range(first, self.substeps):
            grid_end = self._grid(t0, t1, i)
            while ta < grid_end:
                tb, time_event = grid_end, False
                due = self.next_time_event
                if due is not None and due <= grid_end:
                    if due <= ta:  # announced for the current instant: handle it here
                        self._event_at()
                        x0 = self.x
                        events += 1
                        self._count(events, ta)
                        continue
                    tb, time_event = due, True
                access.read_derivatives()  # the FMU is at (ta, x0)
                k1 = access.dx[:]
                x1 = self._rk4(ta, x0, k1, tb)
                access.read_event_indicators()
                z1 = list(access.z)
                state_event = crossed(self.z, z1)
                if state_event:
                    x1, z1, tb, time_event = self._locate(ta, x0, k1, tb, x1, z1, time_event)
                enter, terminate = access.completed_step()
                if terminate:
                    raise termination(access, tb)
                if state_event or time_event or enter:
                    self._event_at()
                    x1 = self.x
                    events += 1
                    self._count(events, tb)
                else:
                    self.z = z1
                ta, x0 = tb, x1
        self.x = x0

    def _locate(
        self, ta: float, x0: list[float], k1: list[float], tb: float,
        x1: list[float], z1: list[float], time_event: bool,
    ) -> tuple[list[float], list[float], float, bool]:
        """Shorten the sub-step [ta, tb] to its first state event: (states, indicators, time,
        whether a time event still falls at that time)."""
        access = self.access
        full = tb - ta
        reached = {full: x1}

        def indicators_at(d: float) -> list[float]:
            reached[d] = self._rk4(ta, x0, k1, ta + d)
            access.read_event_indicators()
            return list(access.z)

        length, left_there = locate_state_event(indicators_at, full, self.z, z1, self.event_tolerance)
        t_event = tb if length == full else ta + length
        if not left_there:
            reached[length] = self._rk4(ta, x0, k1, t_event)
            access.read_event_indicators()
        return reached[length], list(access.z), t_event, time_event and length == full

    def _event_at(self, in_event_mode: Callable[[], None] | None = None) -> None:
        """Event mode where the FMU is now, the event iteration, and back to continuous time."""
        self.next_time_event = handle_event(self.access, in_event_mode)
        self.x = list(self.access.x)
        self.z = list(self.access.z)

    def _count(self, events: int, t: float) -> None:
        if events > MAX_EVENTS_PER_STEP:
            raise FmuError(
                f"{self.access.path}: more than {MAX_EVENTS_PER_STEP} events in one macro step "
                f"(chattering?) at t={t:.9g}"
            )
