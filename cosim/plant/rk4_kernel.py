"""The hot path: one RK4 sub-step of an FMU without events, as straight-line Python.

Per sub-step it makes the FMI calls RK4 needs and no others (k1 needs only getDerivatives:
the FMU is already at the sub-step's start): 4 getDerivatives, 2 setTime, 4
setContinuousStates, and completedIntegratorStep unless the FMU declares it unneeded.
The arithmetic is on Python floats, written out per state: for a handful of states a loop
(comprehension or numpy call) costs more than the arithmetic itself. The source is generated
for the FMU's number of states, once; it reads the derivatives by unpacking a memoryview and
writes states with struct.pack_into, the cheapest conversions between a C buffer and Python
floats measured here. Plain IEEE float arithmetic (no BLAS, no fused multiply-add) also keeps
results the same on every machine.

The formulas (``a + hh*k`` per stage, ``a + h6*(k1 + 2*(k2 + k3) + k4)`` at the end) are the
ones the event-handling path in me_rk4.py uses, so both paths give the same bits.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from functools import cache

from cosim.plant.fmi_access import FmiAccess

Substep = Callable[[Sequence[float], float, float], tuple[float, ...]]


def _names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}{i}" for i in range(n)]


def _call(expression: str, role: str) -> list[str]:
    return [f"    s = {expression}", "    if s:", f"        check(s, names[{role!r}])"]


@cache
def _source(nx: int, completed_step: bool) -> str:
    a, p, q, r, w = (_names(letter, nx) for letter in "apqrw")

    def target(names: list[str]) -> str:
        return "[" + ", ".join(names) + "]"

    def stage(step: str, k: list[str]) -> str:
        return "    pack(xb, 0, " + ", ".join(f"{ai} + {step} * {ki}" for ai, ki in zip(a, k)) + ")"

    b = _names("b", nx)
    final = [f"    {bi} = {ai} + h6 * ({pi} + 2.0 * ({qi} + {ri}) + {wi})" for bi, ai, pi, qi, ri, wi in zip(b, a, p, q, r, w)]
    lines = [
        "def substep(x0, ta, tb):",
        "    h = tb - ta",
        "    hh = 0.5 * h",
        *_call("get_d(c, db, nx)", "get_derivatives"),
        f"    {target(a)} = x0",
        f"    {target(p)} = derivatives",
        "    tm.value = ta + hh",
        *_call("set_t(c, tm)", "set_time"),
        stage("hh", p),
        *_call("set_x(c, xb, nx)", "set_states"),
        *_call("get_d(c, db, nx)", "get_derivatives"),
        f"    {target(q)} = derivatives",
        stage("hh", q),
        *_call("set_x(c, xb, nx)", "set_states"),
        *_call("get_d(c, db, nx)", "get_derivatives"),
        f"    {target(r)} = derivatives",
        "    tm.value = tb",
        *_call("set_t(c, tm)", "set_time"),
        stage("h", r),
        *_call("set_x(c, xb, nx)", "set_states"),
        *_call("get_d(c, db, nx)", "get_derivatives"),
        f"    {target(w)} = derivatives",
        "    h6 = h / 6.0",
        *final,
        "    pack(xb, 0, " + ", ".join(b) + ")",
        *_call("set_x(c, xb, nx)", "set_states"),
        *(_call("completed(c, *completed_args)", "completed_step") if completed_step else []),
        "    return (" + "".join(f"{bi}, " for bi in b) + ")",
    ]
    return "\n".join(lines) + "\n"


def plain_substep(access: FmiAccess) -> Substep:
    """``substep(x0, ta, tb) -> x1`` (a tuple): one RK4 step of the FMU from (ta, x0), where
    it must be, to tb, leaving it there. Afterwards ``access.enter_flag`` and
    ``access.terminate_flag`` hold what completedIntegratorStep said."""
    raw = access.raw
    namespace = {
        "c": access.c,
        "get_d": raw.get_derivatives,
        "set_t": raw.set_time,
        "set_x": raw.set_states,
        "completed": raw.completed_step,
        "completed_args": access.completed_args,
        "tm": access.time,
        "xb": access.x,
        "db": access.dx,
        "derivatives": memoryview(access.dx).cast("B").cast("d"),
        "pack": struct.Struct(f"@{access.nx}d").pack_into,
        "nx": access.nx_c,
        "check": access.check,
        "names": raw.names,
    }
    source = _source(access.nx, access.description.needs_completed_step)
    code = compile(source, f"<rk4 substep, {access.nx} states>", "exec")
    exec(code, namespace)
    return namespace["substep"]
