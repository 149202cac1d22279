"""A plant whose outputs or states stop being finite fails at once, naming the variable, the
plant and the time, instead of stepping on with inf and nan.

The stiff case: the Van der Pol FMU at mu = 30 under RK4 at h = 0.1 s (step size times
stiffness far outside RK4's stability region). Where it blows up, and which variable goes
first, comes from the same RK4 (the formulas of cosim/plant/rk4_kernel.py) on the same
right-hand side (the expression order of fmus/van_der_pol/model.c) in plain Python floats.
"""

from __future__ import annotations

import math
import re

import pytest

from cosim.errors import FmuError
from cosim.fmu.build import ensure_fmu
from cosim.plant.plant import open_plant
from cosim.plant.ports import PortBinding, PortMap
from cosim.plant.solver import SolverSettings

MU, H = 30.0, 0.1


def rhs(x: list[float]) -> list[float]:
    x0, x1 = x
    return [x1, MU * (1.0 - x0 * x0) * x1 - x0]


def rk4(x0: list[float], h: float) -> list[float]:
    hh = 0.5 * h
    p = rhs(x0)
    q = rhs([a + hh * k for a, k in zip(x0, p)])
    r = rhs([a + hh * k for a, k in zip(x0, q)])
    w = rhs([a + h * k for a, k in zip(x0, r)])
    h6 = h / 6.0
    return [a + h6 * (pi + 2.0 * (qi + ri) + wi) for a, pi, qi, ri, wi in zip(x0, p, q, r, w)]


def blow_up() -> tuple[int, str, float]:
    """(steps until the first non-finite state, the first such state's name, its value)."""
    x = [2.0, 0.0]
    for step in range(1, 1000):
        x = rk4(x, H)
        for name, value in zip(("x0", "x1"), x):
            if not math.isfinite(value):
                return step, name, value
    raise AssertionError("RK4 did not blow up")


@pytest.fixture
def vdp(fmi_version: int):
    return ensure_fmu("van_der_pol", fmi_version)


def fails_after(plant, steps: int) -> str:
    """Step until the plant fails; check it failed in step ``steps``; its message."""
    for _ in range(steps - 1):
        plant.step(plant.time, H, ())
    with pytest.raises(FmuError) as caught:
        plant.step(plant.time, H, ())
    message = str(caught.value)
    assert "\n" not in message
    return message


def at_time(message: str, prefix: str) -> float:
    match = re.fullmatch(re.escape(prefix) + r" at t = (?P<t>\S+) s", message)
    assert match, message
    return float(match["t"])


def test_a_blown_up_output_is_named_with_the_plant_and_the_time(vdp):
    steps, name, value = blow_up()
    assert (steps, name, value) == (4, "x1", math.inf)  # x0 is still finite (-5e246) then
    with open_plant(vdp, inputs=(), outputs=("x0", "x1"), parameters={"mu": MU},
                    solver=SolverSettings(method="rk4"), instance_name="vessel_v2") as plant:
        message = fails_after(plant, steps)
        t = at_time(message, f"{vdp}: instance vessel_v2: output {name!r} is {value!r}")
        assert t == pytest.approx(steps * H, abs=1e-12)
        with pytest.raises(FmuError) as again:
            plant.step(plant.time, H, ())
        assert str(again.value) == (f"{vdp}: the plant cannot go on after its FMU failed: "
                                    + message.removeprefix(f"{vdp}: "))


def test_a_state_no_output_shows_is_checked_too(vdp):
    steps, name, value = blow_up()
    with open_plant(vdp, inputs=(), outputs=(), parameters={"mu": MU}) as plant:
        message = fails_after(plant, steps)
    assert at_time(message, f"{vdp}: instance plant: state {name!r} is {value!r}") == pytest.approx(steps * H, abs=1e-12)


def test_a_mapped_output_is_named_by_the_fmu_and_by_its_canonical_name(vdp):
    steps, _, value = blow_up()
    port_map = PortMap(inputs={}, outputs={"speed": PortBinding("x1", scale=2.0)})
    with open_plant(vdp, inputs=(), outputs=("speed",), port_map=port_map, parameters={"mu": MU}) as plant:
        message = fails_after(plant, steps)
    at_time(message, f"{vdp}: instance plant: output 'x1' (canonical 'speed') is {value!r}")


def test_a_non_finite_start_value_fails_the_opening(vdp):
    with pytest.raises(FmuError) as caught:
        open_plant(vdp, inputs=(), outputs=("x0", "x1"), start_values={"x1": math.nan})
    assert str(caught.value) == f"{vdp}: instance plant: output 'x1' is nan at t = 0.0 s"


def test_finite_values_whose_sum_overflows_are_no_failure(vdp):
    start = {"x0": 1.5e308, "x1": 1.5e308}
    with open_plant(vdp, inputs=(), outputs=("x0", "x1"), start_values=start) as plant:
        assert list(plant.outputs()) == [1.5e308, 1.5e308]


def test_a_stable_run_is_untouched(vdp):
    """The same FMU at mu = 1: RK4 stays finite and every step succeeds."""
    with open_plant(vdp, inputs=(), outputs=("x0", "x1")) as plant:
        for _ in range(200):
            x0, x1 = plant.step(plant.time, H, ())
        assert abs(x0) < 2.1 and abs(x1) < 2.8
