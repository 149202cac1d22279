"""Model exchange integrated by fmpy's CVode (SUNDIALS, BDF) across macro steps.

CVode keeps its state (method order, step size, history) from one macro step to the next and
is re-initialised only where the right-hand side or the states change discontinuously: when
the held inputs change at a macro step's start (the plant holds them piecewise constant), after
every event (state, time, step, or one the plant causes to set discrete inputs) and after the
states were moved outside CVode. A restart on every macro step would put CVode back to order 1
and a tiny first step each time, and its accuracy would collapse as macro steps shrink. The
solver stops exactly at each macro step's end (CVodeSetStopTime), so the FMU is never evaluated
beyond the time the master has reached. Results depend only on the FMU, the settings and the
sequence of steps and inputs: they are deterministic.

State events come from CVode's root finding on the event indicators, time events from the
FMU's nextEventTime (CVode is stopped exactly there), step events from completedIntegratorStep.
An interval too short for CVode to start on (a time event a rounding error away from a macro
step's end: CVode refuses with "tout too close to t0") is bridged by one explicit Euler step,
exact to rounding for such a length.
"""

from __future__ import annotations

from collections.abc import Callable
from ctypes import c_double, c_int, c_void_p

import numpy as np
from fmpy.sundials import CVodeSolver
from fmpy.sundials.libraries import sundials_cvode

from cosim.errors import FmuError
from cosim.plant.events import MAX_EVENTS_PER_STEP, crossed, handle_event, termination
from cosim.plant.fmi_access import FmiAccess, RealBlock
from cosim.plant.solver import SolverSettings

# fmpy binds most of CVode but not CVodeSetStopTime, which keeps CVode from stepping past a
# time event (where the FMU's equations may not hold yet)
_set_stop_time = sundials_cvode.CVodeSetStopTime
_set_stop_time.argtypes = [c_void_p, c_double]
_set_stop_time.restype = c_int

_MAX_INTERNAL_STEPS = 100_000
# An interval at most this long (relative to max(1, |t|)) is bridged by an Euler step: CVode
# cannot start on one shorter than 2 unit roundoffs of t, and over 1e-12 |t| an Euler step's
# error, half the second derivative times the length squared, is far below any tolerance.
_SHORTEST_INTERVAL = 1e-12


class _HeldInputs:
    """The input object fmpy's solver wants."""

    def apply(self, t: float) -> None:
        """Nothing to do: the plant holds its inputs over the macro step and has set them."""


class CvodeStepper:
    """Integrates the FMU with CVode to relative tolerance ``spec.rtol`` and absolute tolerance
    ``spec.absolute_tolerance`` times each state's nominal value.

    ``inputs`` is the block the plant writes the FMU's inputs from before each macro step: a
    change of its values restarts the solver there.
    """

    def __init__(
        self, access: FmiAccess, spec: SolverSettings, start_time: float, next_time_event: float | None,
        inputs: RealBlock | None = None,
    ) -> None:
        self.access = access
        self.next_time_event = next_time_event
        self._failure: FmuError | None = None
        self._c = access.c
        self._raw = access.raw
        # fmpy's solver makes its absolute tolerances as rtol times what get_nominals returns
        self._nominal_scale = spec.absolute_tolerance / spec.rtol
        self._inputs = inputs.values if inputs is not None and len(inputs.values) else None
        self._held: list[float] | None = None  # the inputs the solver's history was made with
        self._restart = False  # the solver must be re-initialised from the FMU before it goes on
        self._solver = CVodeSolver(
            nx=access.nx, nz=access.nz,
            get_x=self._get_x, set_x=self._set_x, get_dx=self._get_dx, get_z=self._get_z,
            get_nominals=self._get_nominals, set_time=self._set_time, input=_HeldInputs(),
            startTime=start_time, relativeTolerance=spec.rtol, maxNumSteps=_MAX_INTERNAL_STEPS,
        )

    # -- callbacks from the solver: they must not raise through C, so failures are kept ----

    def _note(self, status: int, role: str) -> None:
        if status > 1 and self._failure is None:
            self._failure = self.access.error(self._raw.names[role], status)

    def _get_x(self, x, n: int) -> None:
        self._note(self._raw.get_states(self._c, x, self.access.nx_c), "get_states")

    def _set_x(self, x, n: int) -> None:
        self._note(self._raw.set_states(self._c, x, self.access.nx_c), "set_states")

    def _get_dx(self, dx, n: int) -> None:
        self._note(self._raw.get_derivatives(self._c, dx, self.access.nx_c), "get_derivatives")

    def _get_z(self, z, n: int) -> None:
        self._note(self._raw.get_event_indicators(self._c, z, self.access.nz_c), "get_event_indicators")

    def _get_nominals(self, nominals, n: int) -> None:  # called from Python (init, reset): may raise
        self.access.nominals(nominals, n)
        for i in range(n):
            nominals[i] *= self._nominal_scale

    def _set_time(self, t: float) -> None:
        self.access.time.value = t
        self._note(self._raw.set_time(self._c, self.access.time), "set_time")

    def _raise_failure(self) -> None:
        if self._failure is not None:
            failure, self._failure = self._failure, None
            raise failure

    # -- stepping ---------------------------------------------------------------------

    def external_event(self, in_event_mode: Callable[[], None]) -> None:
        """An event the plant causes at the FMU's current time: ``in_event_mode`` runs in event
        mode (it sets discrete inputs), then the event iteration; the solver restarts after it."""
        self.next_time_event = handle_event(self.access, in_event_mode)
        self._restart = True

    def advance(self, t0: float, t1: float) -> None:
        """Integrate from ``t0`` (the FMU's current time) to ``t1`` with the inputs held."""
        access = self.access
        if self._inputs is not None:
            inputs = self._inputs[:]
            if inputs != self._held:
                self._held = inputs
                self._restart = True
        t = t0
        for _ in range(MAX_EVENTS_PER_STEP):
            if t >= t1:
                return
            target, time_event = t1, False
            due = self.next_time_event
            if due is not None and due <= t1:
                target, time_event = due, True
            if target > t:
                if target - t <= _SHORTEST_INTERVAL * max(1.0, abs(target)):
                    state_event = self._bridge(t, target)
                    t_reached = target
                else:
                    t_reached, state_event = self._integrate(t, target)
                    access.set_time(t_reached)  # (the solver has already set the states there)
                enter, terminate = access.completed_step()
                if terminate:
                    raise termination(access, t_reached)
                if not (state_event or time_event or enter):
                    t = t_reached
                    continue
            else:
                t_reached = t
            self.next_time_event = handle_event(access)
            self._restart = True
            t = t_reached
        raise FmuError(
            f"{access.path}: more than {MAX_EVENTS_PER_STEP} events in one macro step (chattering?) at t={t!r}"
        )

    def _integrate(self, t: float, target: float) -> tuple[float, bool]:
        """CVode from ``t`` towards ``target``: (time reached, whether a state event stopped it)."""
        solver = self._solver
        if self._restart:
            solver.reset(t)
            self._raise_failure()
            self._restart = False
        _set_stop_time(solver.cvode_mem, target)
        try:
            _, roots, t_reached = solver.step(t, target)
        except RuntimeError as failure:
            self._raise_failure()
            self._restart = True
            raise FmuError(f"{self.access.path}: CVode failed between t={t!r} and t={target!r}: {failure}") from None
        self._raise_failure()
        if np.any(roots):
            return t_reached, True
        return target, False  # CVode stopped at its stop time; take it exactly

    def _bridge(self, t: float, target: float) -> bool:
        """One explicit Euler step over [t, target], too short for CVode; True if an event
        indicator changed its domain over it."""
        access = self.access
        access.read_states()
        access.read_derivatives()
        access.read_event_indicators()
        z = list(access.z)
        d = target - t
        access.x[:] = [a + d * k for a, k in zip(access.x, access.dx)]
        access.set_time(target)
        access.write_states()
        access.read_event_indicators()
        self._restart = True  # the states moved outside the solver
        return crossed(z, access.z)
