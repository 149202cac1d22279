"""Time events next to macro-step ends, and discrete inputs, against the staircase's exact solution.

The staircase FMU (fmus/staircase) integrates dx/dt = level + u + v: ``level`` steps through
level_0..level_3 at the time events E_j = j * step_time (j = 1, 2, 3), ``u`` is a discrete
input (FMI lets it change in event mode only; the FMU fails if it changed in continuous-time
mode), ``v`` a continuous one. With the inputs held over each macro step x is piecewise linear,
so its exact value is a sum of slopes times durations, computed here from the event times and
the step times the plant reports. RK4 and CVode are both exact on a constant slope, so the
only errors are rounding: an event handled a little early or late, or a step that fails, shows.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Sequence

import pytest
from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model
from fmpy.model_description import read_model_description

from cosim.fmu.build import ensure_fmu
from cosim.plant.plant import open_plant
from cosim.plant.ports import PortBinding, PortMap
from cosim.plant.solver import SolverSettings

LEVELS = (1.0, -2.0, 0.5, 3.0)  # the FMU's start values of level_0..level_3
SOLVERS = {"rk4": SolverSettings(method="rk4"), "cvode": SolverSettings(method="cvode", rtol=1e-10)}
TOLERANCE = {"rk4": 1e-12, "cvode": 1e-10}  # rounding over ~100 steps of x ~ 10


@pytest.fixture
def staircase(fmi_version: int):
    return ensure_fmu("staircase", fmi_version)


def events_of(step_time: float) -> list[float]:
    return [j * step_time for j in (1.0, 2.0, 3.0)]  # as the FMU computes (stage + 1) * step_time


def level_at(t: float, events: Sequence[float]) -> float:
    return LEVELS[sum(1 for e in events if t >= e)]


def slope_integral(a: float, b: float, events: Sequence[float]) -> float:
    """Integral of the level over [a, b]."""
    edges = [-math.inf, *events, math.inf]
    pieces = []
    for j, level in enumerate(LEVELS):
        lo, hi = max(a, edges[j]), min(b, edges[j + 1])
        if hi > lo:
            pieces.append(level * (hi - lo))
    return math.fsum(pieces)


def exact_x(times: Sequence[float], inputs: Sequence[tuple[float, ...]], events: Sequence[float]) -> list[float]:
    """x at every step time: times[k] -> times[k + 1] holds the sum of inputs[k]."""
    x, out = 0.0, []
    for a, b, held in zip(times, times[1:], inputs):
        x = math.fsum((x, slope_integral(a, b, events), sum(held) * (b - a)))
        out.append(x)
    return out


def run(path, solver: SolverSettings, h: float, t_end: float, names: tuple[str, ...] = (),
        inputs_at: Callable[[int, float], tuple[float, ...]] = lambda k, t: (),
        parameters: dict[str, float] | None = None):
    """Step the staircase from 0 to t_end with t = plant.time: (step times, inputs, x, level)."""
    with open_plant(path, inputs=names, outputs=("x", "level"), solver=solver, parameters=parameters) as plant:
        times, held, xs, levels = [plant.time], [], [], []
        for k in range(round(t_end / h)):
            held.append(inputs_at(k, plant.time))
            x, level = plant.step(plant.time, h, held[-1])
            times.append(plant.time)
            xs.append(x)
            levels.append(level)
        return times, held, xs, levels


@pytest.mark.parametrize("method", SOLVERS)
@pytest.mark.parametrize("h", [0.1, 0.2, 0.3])
def test_stairs_at_3_6_9_give_the_exact_solution(staircase, method, h):
    times, held, xs, levels = run(staircase, SOLVERS[method], h, 12.0)
    events = events_of(3.0)
    assert times[-1] == pytest.approx(12.0, abs=1e-9)
    assert levels == [level_at(t, events) for t in times[1:]]
    assert max(abs(a - b) for a, b in zip(xs, exact_x(times, held, events))) <= TOLERANCE[method]
    assert xs[-1] == pytest.approx(3 * 1.0 + 3 * -2.0 + 3 * 0.5 + 3 * 3.0, abs=TOLERANCE[method])


def ulp_away(t: float, side: int) -> float:
    return math.nextafter(t, math.inf if side > 0 else -math.inf)


@pytest.mark.parametrize("method", SOLVERS)
@pytest.mark.parametrize("side", [-1, 1], ids=["event-an-ulp-before-a-step-end", "event-an-ulp-after-a-step-end"])
@pytest.mark.parametrize("h", [0.1, 0.3])
def test_a_time_event_one_ulp_from_a_step_end(staircase, method, side, h):
    """An event a rounding error before a step's end leaves CVode an interval it cannot start
    on after the event; one just after leaves it one at the next step's start ("tout too close
    to t0"). Placed one ulp off the step times the plant itself reports (with the events far
    away first), whatever time arithmetic the plant uses."""
    grid, _, _, _ = run(staircase, SOLVERS["rk4"], h, 3.0, parameters={"step_time": 1e9})
    k = round(1.5 / h)
    step_time = ulp_away(grid[k], side)  # E_1 one ulp off a step end; E_2, E_3 land where they land
    events = events_of(step_time)
    times, held, xs, levels = run(staircase, SOLVERS[method], h, 6.0, parameters={"step_time": step_time})
    assert times[:len(grid)] == grid
    assert 0.0 < abs(times[k] - events[0]) < 1e-15
    assert levels == [level_at(t, events) for t in times[1:]]
    assert max(abs(a - b) for a, b in zip(xs, exact_x(times, held, events))) <= TOLERANCE[method]


@pytest.mark.parametrize("method", SOLVERS)
def test_discrete_inputs_are_set_in_event_mode_and_taken(staircase, method):
    """u changes every 10 steps (at the stair times too, t = 3 and 6 with h = 0.1), held in
    between; v changes every step. The FMU refuses to go on after u changed in continuous-time
    mode, so the run itself shows that u was set in event mode; x shows it was taken there."""
    h = 0.1

    def inputs_at(k: int, t: float) -> tuple[float, float]:
        return (0.25 * ((k // 10) % 3) - 0.5, 0.1 * math.sin(0.7 * t))

    events = events_of(3.0)
    times, held, xs, levels = run(staircase, SOLVERS[method], h, 12.0, ("u", "v"), inputs_at)
    assert len({u for u, _ in held}) == 3
    assert levels == [level_at(t, events) for t in times[1:]]
    assert max(abs(a - b) for a, b in zip(xs, exact_x(times, held, events))) <= TOLERANCE[method]


def test_discrete_inputs_through_a_port_map_and_in_any_order(staircase):
    """Canonical names, a scale on the discrete input and the inputs listed discrete last."""
    port_map = PortMap(inputs={"drift": PortBinding("v"), "bias": PortBinding("u", scale=0.5)},
                       outputs={"x": PortBinding("x"), "level": PortBinding("level")})
    with open_plant(staircase, inputs=("drift", "bias"), outputs=("x", "level"), port_map=port_map) as plant:
        for k in range(20):
            plant.step(plant.time, 0.1, (0.2, 2.0 if k < 10 else -2.0))
        assert plant.get_variable("u_held") == -1.0
        x = plant.outputs()[0]
    assert x == pytest.approx(1.0 * (1.0 + 0.2 + 1.0) + 1.0 * (1.0 + 0.2 - 1.0), abs=1e-12)  # 1 s each of u = +-1


def test_the_staircase_refuses_a_discrete_input_changed_in_continuous_time_mode(staircase, fmi_version, tmp_path):
    """What makes the tests above meaningful: the FMU is as strict as FMI allows it to be."""
    md = read_model_description(str(staircase))
    unzipped = extract(str(staircase), unzipdir=str(tmp_path / "unzipped"))
    cls = FMU2Model if fmi_version == 2 else FMU3Model
    fmu = cls(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.modelExchange.modelIdentifier,
              instanceName="strict")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    dx = (ctypes.c_double * 1)()
    get_dx = fmu.getDerivatives if fmi_version == 2 else fmu.getContinuousStateDerivatives
    set_real = fmu.setReal if fmi_version == 2 else fmu.setFloat64

    def get_derivatives() -> list[float]:
        get_dx(dx, 1)
        return list(dx)
    fmu.instantiate()
    try:
        if fmi_version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.newDiscreteStates()
        else:
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        set_real([vr["v"]], [1.0])  # a continuous input: fine in continuous-time mode
        assert list(get_derivatives()) == [1.0 + 1.0]
        fmu.enterEventMode()
        set_real([vr["u"]], [2.0])  # in event mode, and taken by the event iteration
        fmu.newDiscreteStates() if fmi_version == 2 else fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        assert list(get_derivatives()) == [1.0 + 2.0 + 1.0]
        set_real([vr["u"]], [3.0])  # in continuous-time mode: the next evaluation fails
        with pytest.raises(FMICallException):
            get_derivatives()
    finally:
        fmu.freeInstance()
