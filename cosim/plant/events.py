"""Model-exchange event handling shared by the integrators, as FMI 2.0/3.0 prescribe it.

- the event iteration: newDiscreteStates (FMI 2) / updateDiscreteStates (FMI 3) until the FMU
  needs no further iteration, then back to continuous-time mode with states re-read;
- events the importer causes: discrete inputs are set in event mode, then the event iteration;
- state events: an event indicator changing its domain (z > 0 versus z <= 0, FMI's definition)
  across an integrator step, located on the step length to a time tolerance.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from cosim.errors import FmuError
from cosim.plant.fmi_access import FmiAccess

MAX_EVENT_ITERATIONS = 1000
MAX_EVENTS_PER_STEP = 100_000
_MAX_LOCATE_ITERATIONS = 400


def termination(access: FmiAccess, t: float) -> FmuError:
    """The error for an FMU that asked to end the simulation: a plant cannot go on from it."""
    access.failed = True
    last = access.log.last_message() or "(the FMU logged no message)"
    return FmuError(f"{access.path}: the FMU asked to terminate the simulation at t={t:.9g}: {last}")


def event_iteration(access: FmiAccess) -> float | None:
    """Iterate the FMU's discrete states (it is in event mode) and return to continuous time.

    Returns the next time event, or None. On return ``access.x`` and ``access.z`` hold the
    FMU's states and event indicators after the event.
    """
    for _ in range(MAX_EVENT_ITERATIONS):
        update = access.update_discrete_states()
        if update.terminate:
            raise termination(access, access.time.value)
        if not update.needs_more:
            break
    else:
        raise FmuError(
            f"{access.path}: event iteration did not converge in {MAX_EVENT_ITERATIONS} iterations "
            f"at t={access.time.value:.9g}"
        )
    access.enter_continuous_time_mode()
    access.read_states()
    access.read_event_indicators()
    return update.next_time


def handle_event(access: FmiAccess, in_event_mode: Callable[[], None] | None = None) -> float | None:
    """Enter event mode at the FMU's current time and run the event iteration.

    ``in_event_mode`` runs first in event mode: where discrete inputs are set, which FMI allows
    in event mode only (and initialization).
    """
    access.enter_event_mode()
    if in_event_mode is not None:
        in_event_mode()
    return event_iteration(access)


def crossed(before: Sequence[float], after: Sequence[float]) -> bool:
    """True if any event indicator changed its domain (z > 0 versus z <= 0)."""
    return any((a > 0.0) != (b > 0.0) for a, b in zip(before, after))


def locate_state_event(
    indicators_at: Callable[[float], list[float]],
    width: float,
    z_start: list[float],
    z_end: list[float],
    tolerance: float,
) -> tuple[float, bool]:
    """Step length at which the first domain change happens, to within ``tolerance``.

    ``indicators_at(d)`` re-integrates from the step's start over length ``d`` (leaving the FMU
    at that point) and returns the event indicators there. The search is Illinois-weighted
    regula falsi on the earliest crossing indicator, falling back to bisection when the bracket
    stops halving. The result is the bracket's right end: the first point known to lie past the
    crossing, so the FMU sees the changed domain when it handles the event. The flag says
    whether the FMU was last left at that point.
    """
    lo, hi = 0.0, width
    z_lo, z_hi = z_start, z_end
    weight_lo = weight_hi = 1.0
    last_moved = 0  # -1: lo moved last, +1: hi moved last
    left_at_hi = True
    widths = [float("inf"), float("inf")]  # bracket spans of the iterations before
    half_tol = 0.5 * tolerance
    for _ in range(_MAX_LOCATE_ITERATIONS):
        span = hi - lo
        if span <= tolerance:
            break
        if span > 0.5 * widths[-2]:
            trial = lo + 0.5 * span  # regula falsi stalled: bisect
        else:
            trial = hi
            for a, b in zip(z_lo, z_hi):
                if (a > 0.0) != (b > 0.0):
                    fa, fb = a * weight_lo, b * weight_hi
                    trial = min(trial, lo + span * fa / (fa - fb) if fa != fb else lo + 0.5 * span)
        trial = min(max(trial, lo + half_tol), hi - half_tol)
        z_trial = indicators_at(trial)
        if crossed(z_lo, z_trial):
            hi, z_hi, weight_hi = trial, z_trial, 1.0
            if last_moved == 1:
                weight_lo *= 0.5
            last_moved, left_at_hi = 1, True
        else:
            lo, z_lo, weight_lo = trial, z_trial, 1.0
            if last_moved == -1:
                weight_hi *= 0.5
            last_moved, left_at_hi = -1, False
        widths.append(span)
    return hi, left_at_hi
