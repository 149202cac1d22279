"""The hot path: RK4 on an FMU without events (no event indicators, no time event due), in C.

Through ctypes each FMI call costs 0.4-0.8 us, most of a macro step; _rk4.c makes them from
C, a whole macro step (setReal of the inputs, one sub-step, getReal of the outputs) in one
call from Python. Per sub-step it makes the FMI calls RK4 needs and no others (k1 needs only
getDerivatives: the FMU is already at the sub-step's start): 4 getDerivatives, 2 setTime, 4
setContinuousStates, and completedIntegratorStep unless the FMU declares it unneeded. Its
arithmetic is that of the event path in me_rk4.py (``a + hh*k`` per stage,
``a + h6*(k1 + 2*(k2 + k3) + k4)`` at the end), term by term and compiled without fused
multiply-adds, so both paths give the same bits, on every machine.

This module binds a kernel to one FMU instance, once: the addresses of its functions and of
the buffers fmi_access.py gives them. A kernel's result is 0, EVENT (completedIntegratorStep
asked for event mode or to terminate), or a failed call, raised here as FmiAccess.check would.
"""

from __future__ import annotations

from ctypes import Array, addressof, c_double, c_void_p, cast
from typing import NoReturn

from cosim.plant._rk4 import CALLS, Kernel
from cosim.plant.fmi_access import FmiAccess, RawFunction, RealBlock


def _address(function: RawFunction) -> int:
    return cast(function, c_void_p).value or 0


def _block(function: RawFunction, block: RealBlock) -> tuple[int, int, int, int]:
    return _address(function), addressof(block.vrs), block.n.value, addressof(block.values)


def plain_kernel(access: FmiAccess, states: Array[c_double], inputs: RealBlock, outputs: RealBlock) -> Kernel:
    """The kernel of an instantiated model-exchange FMU. ``states`` holds the states at the
    FMU's current time: each sub-step starts from them and leaves its result there."""
    raw = access.raw
    completed = _address(raw.completed_step) if access.description.needs_completed_step else 0
    return Kernel(
        access.version,
        access.c.value,
        (_address(raw.set_time), _address(raw.set_states), _address(raw.get_derivatives), completed),
        (addressof(access.enter_flag), addressof(access.terminate_flag)),
        (addressof(states), addressof(access.x), addressof(access.dx), addressof(access.time)),
        access.nx,
        _block(access.set_real_raw, inputs),
        _block(access.get_real_raw, outputs),
        (access, states, inputs, outputs),  # the kernel points into these
    )


def raise_failure(access: FmiAccess, result: int) -> NoReturn:
    """The FmuError of the FMI call a kernel's ``result`` (neither 0 nor EVENT) names."""
    role = CALLS[(result & 7) - 1]
    names = {**access.raw.names, "set_inputs": access.set_real_name, "get_outputs": access.get_real_name}
    raise access.error(names[role], result >> 3)
