"""Cost of one vessel macro step (h = 0.1 s) against the cost of the bare FMI calls that step
makes: the same functions with the same arguments, as many times, in the same order, called
through ctypes, and no arithmetic. Model exchange (RK4, 1 sub-step): setReal(inputs), the
sub-step's calls, getReal(outputs), which the plant makes from C in one call (rk4_kernel.py,
_rk4.c), so there the step costs less than its calls through ctypes (ratio below 1);
co-simulation: setReal, doStep, getReal through ctypes in both (the FMU's own RK4 inside doStep
is in both). Both are timed in the same run, interleaved in rounds so that load from other
processes hits both alike; the medians and their ratio are printed. Goal: ratio <= 2.

FMI 1.0 has one FMU per interface (vessel3dof-fmi1me.fmu, vessel3dof-fmi1cs.fmu); its exported
functions carry the model identifier, and model exchange always needs completedIntegratorStep.

The Otter USV (`--model otter`) is a pythonfmu FMU: FMI 2.0 co-simulation whose doStep runs
Python (10 RK4 sub-steps of its own at h = 0.1 s), driven by its own variable names.

    python benchmarks/plant_step.py [--fmi 1|2|3] [--interface me|cs] [--rounds 31] [--steps 2000]
    python benchmarks/plant_step.py --model otter
    python benchmarks/plant_step.py --all      # every FMI version and interface, and the Otter
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.fmu.build import ensure_fmu
from cosim.fmu.python_models import ensure_python_fmu
from cosim.plant.plant import Plant, open_plant
from cosim.plant.solver import SolverSettings

H = 0.1
TAU = (250.0, 30.0, 12.0)
# model -> (its ports: inputs, outputs), for plants driven by the FMU's own variable names
PORTS = {"vessel3dof": (VESSEL_INPUTS, VESSEL_OUTPUTS), "otter": (("X_cmd", "Y_cmd", "N_cmd"), ("north", "east", "heading_deg"))}


def bare_me_calls(plant: Plant) -> tuple[Callable[[], None], int]:
    """One model-exchange macro step's FMI calls without the plant, in _rk4.c's order, and how
    many they are."""
    access = plant._access  # the benchmark needs the very functions and buffers the plant uses
    raw, c = access.raw, access.c
    get_d, set_t, set_x, completed = raw.get_derivatives, raw.set_time, raw.set_states, raw.completed_step
    x, dx, nx, tm, completed_args = access.x, access.dx, access.nx_c, access.time, access.completed_args
    set_real, get_real = access.set_real_raw, access.get_real_raw
    input_args, output_args = plant._in.block.args, plant._out.block.args
    needs_completed = access.description.needs_completed_step

    def calls() -> None:
        set_real(*input_args)
        get_d(c, dx, nx)
        set_t(c, tm)
        set_x(c, x, nx)
        get_d(c, dx, nx)
        set_x(c, x, nx)
        get_d(c, dx, nx)
        set_t(c, tm)
        set_x(c, x, nx)
        get_d(c, dx, nx)
        set_x(c, x, nx)
        if needs_completed:
            completed(c, *completed_args)
        get_real(*output_args)

    return calls, 12 + int(needs_completed)


def bare_cs_calls(plant: Plant) -> tuple[Callable[[], None], int]:
    """One co-simulation macro step's FMI calls without the plant: setReal, doStep, getReal.
    The communication point must move on (the FMU checks it), so it is set per call."""
    access = plant._access
    c, tm, step, do_step = access.c, access.time, access._step_size, access._do_step
    if plant.fmi_version == 1:  # newStep
        rest: tuple = (access._new_step,)
    elif plant.fmi_version == 2:  # noSetFMUStatePriorToCurrentPoint
        rest = (access.no_set_prior,)
    else:  # FMI 3: noSetFMUStatePriorToCurrentPoint and four outputs
        rest = (access.no_set_prior, *access._step_outputs)
    set_real, get_real = access.set_real_raw, access.get_real_raw
    input_args, output_args = plant._in.block.args, plant._out.block.args
    tick = [round(plant.time / H)]
    step.value = H

    def calls() -> None:
        set_real(*input_args)
        tm.value = tick[0] * H
        tick[0] += 1
        do_step(c, tm, step, *rest)
        get_real(*output_args)

    return calls, 3


def per_call_us(run: Callable[[], None], count: int) -> float:
    start = time.perf_counter_ns()
    for _ in range(count):
        run()
    return (time.perf_counter_ns() - start) / count / 1000.0


def measure(model: str, fmi: int, interface: str, rounds: int, steps: int) -> tuple[float, float, int]:
    """Medians over rounds of (plant.step, bare calls) in us per macro step, and the call count."""
    fmu = ensure_python_fmu(model) if model == "otter" else ensure_fmu(model, fmi, interface=interface)
    inputs, outputs = PORTS[model]

    def opened() -> Plant:
        return open_plant(fmu, inputs=inputs, outputs=outputs, interface=interface, solver=SolverSettings())

    # co-simulation: the bare calls move the FMU's clock, so they get an instance of their own
    with opened() as plant, opened() as other:
        tick = [0]

        def macro_step() -> None:
            plant.step(tick[0] * H, H, TAU)  # t = tick * h, as an agent steps its plant
            tick[0] += 1

        floor, calls = bare_me_calls(plant) if interface == "me" else bare_cs_calls(other)
        step_us: list[float] = []
        floor_us: list[float] = []
        per_call_us(macro_step, steps)  # warm up
        per_call_us(floor, steps)
        for _ in range(rounds):
            step_us.append(per_call_us(macro_step, steps))
            floor_us.append(per_call_us(floor, steps))
    return statistics.median(step_us), statistics.median(floor_us), calls


def report(model: str, fmi: int, interface: str, rounds: int, steps: int) -> None:
    step_median, floor_median, calls = measure(model, fmi, interface, rounds, steps)
    ratio = step_median / floor_median
    how = "model exchange, RK4, 1 sub-step" if interface == "me" else "co-simulation, doStep (10 RK4 steps inside)"
    print(f"{model} FMI {fmi}.0, {how}, h = {H} s")
    print(f"  {rounds} rounds x {steps} steps, medians over rounds")
    print(f"  plant.step            {step_median:8.2f} us per macro step")
    print(f"  bare FMI calls        {floor_median:8.2f} us ({calls} calls, {floor_median / calls:.2f} us each)")
    print(f"  ratio step / floor    {ratio:8.2f}   (goal <= 2.00: {'met' if ratio <= 2.0 else 'NOT met'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", choices=tuple(PORTS), default="vessel3dof")
    parser.add_argument("--fmi", type=int, choices=(1, 2, 3), default=2)
    parser.add_argument("--interface", choices=("me", "cs"), default="me")
    parser.add_argument("--all", action="store_true", help="every FMI version with both interfaces")
    parser.add_argument("--rounds", type=int, default=31)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    if args.all:
        targets = [("vessel3dof", v, i) for v in (1, 2, 3) for i in ("me", "cs")] + [("otter", 2, "cs")]
    elif args.model == "otter":  # one FMU: FMI 2.0 co-simulation
        targets = [("otter", 2, "cs")]
    else:
        targets = [(args.model, args.fmi, args.interface)]
    for model, fmi, interface in targets:
        report(model, fmi, interface, args.rounds, args.steps)


if __name__ == "__main__":
    main()
