"""Multirate time: how close the co-simulated fleet comes to continuous-time control as each
agent's own loop runs faster than the exchange.

The exchange (lockstep) step stays h; `time.control_step` is the step at which each agent reads
its plant, evaluates the law with its neighbours' xi_j of the tick held, and steps plant and
controller state between exchanges. The baseline is the monolithic continuous-time closed loop
(`agents/cpf/reference.py: simulate_reference`: every plant and controller in one ODE, DOP853 at
1e-10, control continuous, coupling continuous), built from the same run plan: the laws from
each vessel's resolved settings, the true plants from the FMU's own parameters, the initial
state from the scenario and the drawn initial estimates from the log's first record. The figure
is each vessel's largest position deviation from it, over the reference's samples.

Two more rows at the smallest control step say where the rest of the error is: the neighbours'
xi_j held exactly as received (`CpfController.carry_neighbours_forward = False`: the coupling
then mistakes the fleet's common motion since the exchange for disagreement), and, with
`--full-rate`, the single-rate run that exchanges at every control step (h = control_step: the
message rate the multirate run saves).

    python benchmarks/multirate.py [--scenario configs/paper.yaml] [--duration 600] [--step 0.1]
                                   [--control-steps 0.1 0.05 0.02 0.01] [--full-rate]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from agents.cpf.controller import CpfController, build_cpf_controller
from agents.cpf.model import VesselParameters
from agents.cpf.reference import FleetSetup, ReferenceSolution, simulate_reference
from cosim.config.loading import load_scenario
from cosim.locations import CONFIGS
from cosim.log.reader import RunLog, load_run
from cosim.plan import RunPlan, make_plan, plant_parameters
from cosim.run import run_scenario

SAMPLE_PERIOD = 0.5  # s between the reference's samples (a multiple of every step)
PARAMETERS = ("m_u", "m_v", "I_r", "X_u", "X_uu", "Y_uv", "Y_ur", "N_r", "N_rr")


def reference_setup(plan: RunPlan, log: RunLog) -> FleetSetup:
    """The plan's closed loop for `simulate_reference`: the same laws, the plants' own truth,
    the scenario's start and the controller state of the log's first record."""
    if plan.controller.name != "cpf":
        raise SystemExit(f"the reference is the CPF closed loop; this scenario's controller is {plan.controller.name!r}")
    index = {vessel.id: vessel.index for vessel in plan.vessels}
    c0 = []
    for vessel in plan.vessels:
        f = log.vessels[vessel.id]
        c0.append((f["gamma"][0], f["gamma_dot"][0], *f["nu_c_hat"][0], *f["phi_hat"][0]))
    current = plan.scenario.current
    return FleetSetup(
        laws=tuple(build_cpf_controller(vessel.controller, vessel.path).law for vessel in plan.vessels),
        edges=tuple(sorted((min(index[a], index[b]), max(index[a], index[b])) for a, b in plan.edges if index[a] < index[b])),
        vessels=tuple(
            VesselParameters(**{name: plant_parameters(vessel.fmu)[name] for name in PARAMETERS})
            for vessel in plan.vessels
        ),
        current=np.array((current.u_c, current.v_c)),
        eta0=np.array([vessel.initial[:3] for vessel in plan.vessels]),
        nu_r0=np.array([vessel.initial[3:] for vessel in plan.vessels]),
        c0=np.array(c0),
    )


def deviation(log: RunLog, ids: list[str], reference: ReferenceSolution, step: float) -> np.ndarray:
    """Each vessel's largest distance (m) from the reference's position at its sample times."""
    every = round(SAMPLE_PERIOD / step)
    ticks = np.arange(len(reference.t)) * every
    if not np.allclose(log.t[ticks], reference.t, rtol=0, atol=1e-9):
        raise AssertionError("log and reference sample different times")
    xy = np.stack([np.column_stack((log.vessels[v]["x"][ticks], log.vessels[v]["y"][ticks])) for v in ids], axis=1)
    return np.hypot(*np.moveaxis(xy - reference.eta[:, :, :2], 2, 0)).max(axis=0)


class Runner:
    """Runs of one scenario and their deviations from one reference (every run starts alike)."""

    def __init__(self, scenario: Path, duration: float, folder: Path) -> None:
        self.scenario, self.duration, self.folder = scenario, duration, folder
        self.reference: ReferenceSolution | None = None
        self.reference_wall = 0.0

    def deviation(self, step: float, control_step: float) -> tuple[int, np.ndarray, float]:
        """(sub-steps, each vessel's largest deviation, wall time of the run)."""
        overrides = [f"time.duration={self.duration}", f"time.step={step}", f"time.control_step={control_step}"]
        scenario = load_scenario(self.scenario, [*overrides, "log.figures=false"])
        log_path = self.folder / f"run-{len(list(self.folder.iterdir()))}.mcap"
        started = time.perf_counter()
        run_scenario(scenario, run_id=log_path.stem, log_path=log_path, figures=False)
        wall = time.perf_counter() - started
        log, plan = load_run(log_path), make_plan(scenario)
        if self.reference is None:
            started = time.perf_counter()
            self.reference = simulate_reference(reference_setup(plan, log), self.duration, SAMPLE_PERIOD)
            self.reference_wall = time.perf_counter() - started
        self.ids = list(plan.ids)
        return scenario.time.sub_steps, deviation(log, self.ids, self.reference, step), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=CONFIGS / "paper.yaml")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    parser.add_argument("--step", type=float, default=0.1, help="exchange step h, s")
    parser.add_argument("--control-steps", type=float, nargs="+", default=[0.1, 0.05, 0.02, 0.01])
    parser.add_argument("--full-rate", action="store_true", help="also exchange at the smallest control step")
    args = parser.parse_args()

    started = time.perf_counter()
    rows = []
    finest = min(args.control_steps)
    with tempfile.TemporaryDirectory(prefix="cosim-multirate-") as scratch:
        runner = Runner(args.scenario, args.duration, Path(scratch))
        for control_step in args.control_steps:
            rows.append((f"{control_step:g}", f"{args.step:g}", *runner.deviation(args.step, control_step)))
        CpfController.carry_neighbours_forward = False
        try:
            rows.append((f"{finest:g}, xi_j as received", f"{args.step:g}", *runner.deviation(args.step, finest)))
        finally:
            CpfController.carry_neighbours_forward = True
        if args.full_rate:
            rows.append((f"{finest:g}, single rate", f"{finest:g}", *runner.deviation(finest, finest)))

    print(f"{args.scenario.name}, {args.duration:g} s: largest position deviation (m) from the continuous-time "
          f"reference, sampled every {SAMPLE_PERIOD:g} s (reference: {runner.reference_wall:.1f} s)")
    print(f"{'control_step (s)':>28} {'h (s)':>6} {'sub-steps':>9} " + " ".join(f"{v:>7}" for v in runner.ids)
          + f" {'wall (s)':>8}")
    for label, step, sub_steps, worst, wall in rows:
        print(f"{label:>28} {step:>6} {sub_steps:>9d} " + " ".join(f"{d:>7.3f}" for d in worst) + f" {wall:>8.2f}")
    worst = {label: deviations.max() for label, _, _, deviations, _ in rows}
    coarse, fine = f"{max(args.control_steps):g}", f"{finest:g}"
    print(f"worst vessel: {worst[coarse]:.3f} m at control step {coarse} s, {worst[fine]:.3f} m at {fine} s "
          f"(factor {worst[coarse] / worst[fine]:.1f}); total {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
