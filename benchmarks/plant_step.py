"""Cost of one vessel macro step (model exchange, RK4, h = 0.1 s, 1 sub-step) against the cost
of the bare FMI calls that step makes: the same ctypes functions with the same arguments, as
many times, in the same order, and no arithmetic. Both are timed in the same run, interleaved
in rounds so that load from other processes hits both alike; the medians and their ratio are
printed. Goal: ratio <= 2.

    python benchmarks/plant_step.py [--fmi 2|3] [--rounds 31] [--steps 2000]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.fmu.build import ensure_fmu
from cosim.plant.plant import Plant, open_plant
from cosim.plant.solver import SolverSettings

H = 0.1
TAU = (250.0, 30.0, 12.0)


def bare_calls(plant: Plant) -> Callable[[], None]:
    """One macro step's FMI calls without the plant: setReal(inputs), the RK4 sub-step's calls
    (rk4_kernel.py), getReal(outputs)."""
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

    return calls


def per_call_us(run: Callable[[], None], count: int) -> float:
    start = time.perf_counter_ns()
    for _ in range(count):
        run()
    return (time.perf_counter_ns() - start) / count / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    parser.add_argument("--rounds", type=int, default=31)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()

    fmu = ensure_fmu("vessel3dof", args.fmi)
    with open_plant(fmu, inputs=VESSEL_INPUTS, outputs=VESSEL_OUTPUTS, interface="me", solver=SolverSettings()) as plant:
        clock = [plant.time]

        def macro_step() -> None:
            plant.step(clock[0], H, TAU)
            clock[0] = plant.time

        floor = bare_calls(plant)
        needs_completed = plant._access.description.needs_completed_step
        calls_per_step = 12 + int(needs_completed)
        step_us: list[float] = []
        floor_us: list[float] = []
        per_call_us(macro_step, args.steps)  # warm up
        for _ in range(args.rounds):
            step_us.append(per_call_us(macro_step, args.steps))
            floor_us.append(per_call_us(floor, args.steps))

    step_median = statistics.median(step_us)
    floor_median = statistics.median(floor_us)
    ratio = step_median / floor_median
    print(f"vessel3dof FMI {args.fmi}.0, model exchange, RK4, h = {H} s, 1 sub-step")
    print(f"  {args.rounds} rounds x {args.steps} steps, medians over rounds")
    print(f"  plant.step            {step_median:8.2f} us per macro step")
    print(f"  bare FMI calls        {floor_median:8.2f} us ({calls_per_step} calls, "
          f"{floor_median / calls_per_step:.2f} us each)")
    print(f"  ratio step / floor    {ratio:8.2f}   (goal <= 2.00: {'met' if ratio <= 2.0 else 'NOT met'})")


if __name__ == "__main__":
    main()
