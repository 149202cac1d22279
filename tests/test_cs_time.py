"""Co-simulation time: the communication points an FMU is asked for are the caller's tick times
k h to the bit, and a stop time is declared only when asked for, and then never overshot.

An agent steps its plant with t = tick * h. Adding h to t instead (t + h) lands an ulp off the
next tick time for about a third of the ticks at h = 0.1, and an ulp past a stop time N h for
some N; the project's FMU, like strict FMI 1.0 slaves, refuses any step that ends past a
declared stop time, so these tests would fail on accumulated time.
"""

from __future__ import annotations

from ctypes import byref, c_double
from pathlib import Path

import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.errors import FmuError
from cosim.fmu.build import ensure_fmu
from cosim.plant.plant import Plant, open_plant

H = 0.1
TAU = (300.0, 20.0, 10.0)
DO_STEP = {1: "fmiDoStep", 2: "fmi2DoStep", 3: "fmi3DoStep"}
# the first N for which (N - 1) h + h rounds past N h
OVERSHOOT_N = next(n for n in range(2, 1000) if (n - 1) * H + H > n * H)


def cs_fmu(version: int, interface: str = "cs") -> Path:
    return ensure_fmu("vessel3dof", version, interface=interface)


def cs_plant(version: int, **kwargs) -> Plant:
    return open_plant(cs_fmu(version), inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface="cs", **kwargs)


def fmu_time(plant: Plant) -> float:
    """The time the FMU itself holds after its last doStep (its last successful time)."""
    access = plant._access  # the FMU's own clock is not part of the plant's interface
    if plant.fmi_version == 3:
        return plant.get_variable("time")
    name = "vessel3dof_fmiGetRealStatus" if plant.fmi_version == 1 else "fmi2GetRealStatus"
    value = c_double()
    assert access.fmu.dll[name](access.c, 2, byref(value)) == 0  # 2: LastSuccessfulTime in FMI 1 and 2
    return value.value


def test_the_grid_really_tells_accumulation_apart():
    assert sum(k * H + H != (k + 1) * H for k in range(60)) > 10
    assert (OVERSHOOT_N - 1) * H + H > OVERSHOOT_N * H


@pytest.mark.parametrize("version", [1, 2, 3])
def test_the_fmu_is_asked_for_exactly_the_tick_times(version):
    with cs_plant(version) as plant:
        access = plant._access
        raw, asked = access._do_step, []

        def recording(c, t, h, *rest):
            asked.append((t.value, h.value))
            return raw(c, t, h, *rest)

        access._do_step = recording
        clock = []
        for k in range(60):
            plant.step(k * H, H, TAU)
            clock.append(fmu_time(plant))
        assert plant.time == 60 * H
    assert [t for t, _ in asked] == [k * H for k in range(60)]
    # the end the FMU computes itself, t + its step size, is the next tick time to the bit
    assert [t + h for t, h in asked] == [(k + 1) * H for k in range(60)]
    assert clock == [(k + 1) * H for k in range(60)]
    assert max(abs(h - H) for _, h in asked) < 1e-14


@pytest.mark.parametrize("version", [1, 2, 3])
def test_a_declared_stop_time_is_reached_and_never_passed(version):
    stop = OVERSHOOT_N * H
    path = cs_fmu(version)
    with cs_plant(version, stop_time=stop) as plant:
        for k in range(OVERSHOOT_N):
            plant.step(k * H, H, TAU)
        assert plant.time == stop and fmu_time(plant) == stop
        with pytest.raises(ValueError) as caught:
            plant.step(stop, H, TAU)
        assert str(caught.value) == f"{path}: the step would end at t={(OVERSHOOT_N + 1) * H!r}, past the stop time {stop!r}"


@pytest.mark.parametrize("version", [1, 2, 3])
def test_the_fmu_refuses_the_accumulated_step_past_its_stop_time(version):
    """What the plant avoids: doStep((N - 1) h, h) ends an ulp past N h, and the FMU says no."""
    stop = OVERSHOOT_N * H
    path = cs_fmu(version)
    with cs_plant(version, stop_time=stop) as plant:
        for k in range(OVERSHOOT_N - 1):
            plant.step(k * H, H, TAU)
        start = (OVERSHOOT_N - 1) * H
        with pytest.raises(FmuError) as caught:
            plant._access.do_step(start, H)
    assert str(caught.value) == (
        f"{path}: {DO_STEP[version]} returned Error at t={start:.9g}: DoStep: the step from {start:.17g} s by "
        f"{H:.17g} s ends at {start + H:.17g} s, past the stop time {stop:.17g} s declared at initialization")


@pytest.mark.parametrize("version", [1, 2, 3])
def test_no_stop_time_is_declared_unless_asked(version, monkeypatch):
    told = []
    if version == 2:
        original = FMU2Slave.setupExperiment
        monkeypatch.setattr(FMU2Slave, "setupExperiment",
                            lambda self, tolerance=None, startTime=0.0, stopTime=None:
                            (told.append(stopTime), original(self, tolerance, startTime, stopTime))[1])
    elif version == 3:
        original = FMU3Slave.enterInitializationMode
        monkeypatch.setattr(FMU3Slave, "enterInitializationMode",
                            lambda self, tolerance=None, startTime=0.0, stopTime=None:
                            (told.append(stopTime), original(self, tolerance, startTime, stopTime))[1])
    with cs_plant(version) as plant:
        for k in range(3 * OVERSHOOT_N):  # far past any stop time a test above declared
            plant.step(k * H, H, TAU)
        assert fmu_time(plant) == 3 * OVERSHOOT_N * H
    assert told == ([] if version == 1 else [None])


def test_model_exchange_keeps_to_a_stop_time_too():
    stop = OVERSHOOT_N * H
    with open_plant(ensure_fmu("vessel3dof", 2), inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface="me",
                    stop_time=stop) as plant:
        for k in range(OVERSHOOT_N):
            plant.step(k * H, H, TAU)
        assert plant.time == stop
        with pytest.raises(ValueError, match="past the stop time"):
            plant.step(stop, H, TAU)


def test_steps_off_the_grid_end_at_t_plus_h():
    """Only a t on start_time + k h is taken as a tick time; any other t steps by h as given."""
    with cs_plant(2, start_time=10.0) as plant:
        plant.step(10.0, H, TAU)
        assert plant.time == 10.0 + H  # on the grid of the start time: 10 + 1 h
        t = plant.time + 1e-12  # within the plant's time tolerance, but off the grid
        plant.step(t, H, TAU)
        assert plant.time == t + H
