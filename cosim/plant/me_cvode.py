"""Model exchange integrated by fmpy's CVode (SUNDIALS, BDF) over each macro step.

The solver is re-initialised at every macro step: the held inputs change there, so the
right-hand side is discontinuous and the method's history would be wrong across it; this
also makes a step depend only on the FMU state it starts from. State events come from
CVode's root finding on the event indicators, time events from the FMU's nextEventTime
(CVode is stopped exactly there), step events from completedIntegratorStep.
"""

from __future__ import annotations

from ctypes import c_double, c_int, c_void_p

import numpy as np
from fmpy.sundials import CVodeSolver
from fmpy.sundials.libraries import sundials_cvode

from cosim.errors import FmuError
from cosim.plant.events import MAX_EVENTS_PER_STEP, handle_event, termination
from cosim.plant.fmi_access import FmiAccess
from cosim.plant.solver import SolverSettings

# fmpy binds most of CVode but not CVodeSetStopTime, which keeps CVode from stepping past a
# time event (where the FMU's equations may not hold yet)
_set_stop_time = sundials_cvode.CVodeSetStopTime
_set_stop_time.argtypes = [c_void_p, c_double]
_set_stop_time.restype = c_int

_MAX_INTERNAL_STEPS = 100_000


class _HeldInputs:
    """The input object fmpy's solver wants."""

    def apply(self, t: float) -> None:
        """Nothing to do: the plant holds its inputs over the macro step and has set them."""


class CvodeStepper:
    """Integrates the FMU with CVode to relative tolerance ``spec.rtol``."""

    def __init__(self, access: FmiAccess, spec: SolverSettings, start_time: float, next_time_event: float | None) -> None:
        self.access = access
        self.next_time_event = next_time_event
        self._failure: FmuError | None = None
        self._c = access.c
        self._raw = access.raw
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

    def _set_time(self, t: float) -> None:
        self.access.time.value = t
        self._note(self._raw.set_time(self._c, self.access.time), "set_time")

    def _raise_failure(self) -> None:
        if self._failure is not None:
            failure, self._failure = self._failure, None
            raise failure

    # -- stepping ---------------------------------------------------------------------

    def advance(self, t0: float, t1: float) -> None:
        """Integrate from ``t0`` (the FMU's current time) to ``t1`` with the inputs held."""
        access = self.access
        solver = self._solver
        solver.reset(t0)
        self._raise_failure()
        t = t0
        for _ in range(MAX_EVENTS_PER_STEP):
            if t >= t1:
                return
            target, time_event = t1, False
            due = self.next_time_event
            if due is not None and due <= t1:
                target, time_event = due, True
            if target > t:
                _set_stop_time(solver.cvode_mem, target)
                try:
                    _, roots, t_reached = solver.step(t, target)
                except RuntimeError as failure:
                    self._raise_failure()
                    raise FmuError(f"{access.path}: CVode failed between t={t:.9g} and t={target:.9g}: {failure}") from None
                self._raise_failure()
                state_event = bool(np.any(roots))
                if not state_event:
                    t_reached = target  # CVode stopped at its stop time; take it exactly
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
            solver.reset(t_reached)
            self._raise_failure()
            t = t_reached
        raise FmuError(
            f"{access.path}: more than {MAX_EVENTS_PER_STEP} events in one macro step (chattering?) at t={t:.9g}"
        )
