"""`cosim fmu simulate FILE.fmu`: one FMU run alone, the way fmpy's command line runs one, so a
user can sanity-check an FMU before plugging it into a scenario.

The run goes through the plant layer (`open_plant`) exactly as a vessel's plant does in a
scenario, with the FMU's own variable names as the ports: every real input is a plant input
(held at its start value, or at the value ``--set`` gives it), every real output is a plant
output, and the other numeric outputs (integers, booleans) are read by name after each step.
``--set`` on a parameter goes to ``parameters=``, on any other variable to ``start_values=``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, TextIO

import numpy as np

from cosim.errors import ConfigError, CosimError, FmuError
from cosim.fmu.runnable import message
from cosim.plant.description import FmuDescription, describe
from cosim.plant.plant import open_plant
from cosim.plant.solver import SolverSettings

Method = Literal["rk4", "cvode", "cs"]
METHODS: tuple[Method, ...] = ("rk4", "cvode", "cs")
_INTERFACE: dict[Method | None, Literal["auto", "me", "cs"]] = {None: "auto", "rk4": "me", "cvode": "me", "cs": "cs"}
_DEFAULT_STOP = 1.0
_DEFAULT_STEPS = 500  # output steps when neither --step nor the FMU's DefaultExperiment says
_DEFAULT_RTOL = SolverSettings().rtol
_GRID_TOLERANCE = 1e-9  # relative: a stop time this close to a multiple of the step is on the grid
# numeric variable types a plant can read by name (FMI 2 names, then FMI 3)
_NUMERIC = frozenset(
    ("Real", "Integer", "Enumeration", "Boolean", "Float64", "Float32",
     "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
)


@dataclass(frozen=True)
class Simulation:
    """One run: ``rows[k]`` is (time, outputs...) after step k, row 0 the initial point."""

    path: Path
    method: Method
    step: float
    columns: tuple[str, ...]  # "time", then the FMU's output variables in its own order
    integral: tuple[bool, ...]  # per column: written as an integer (Integer, Enumeration, Boolean)
    rows: np.ndarray


def parse_settings(items: Sequence[str]) -> dict[str, float]:
    """``NAME=VALUE`` options to a mapping; a malformed item or value is a one-line error."""
    values: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"--set {item}: expected NAME=VALUE")
        try:
            value = float(text)
        except ValueError:
            raise ConfigError(f"--set {item}: {text.strip()!r} is not a number") from None
        if not math.isfinite(value):
            raise ConfigError(f"--set {item}: {text.strip()!r} is not a finite number")
        values[name] = value
    return values


def _description(path: Path, method: Method | None) -> FmuDescription:
    """The FMU checked for the interface ``method`` needs; a wrong method says which would do."""
    interface = _INTERFACE[method]
    try:
        return describe(path, interface)
    except FmuError as refused:
        if interface == "auto":
            raise
        try:
            offered = describe(path, "auto").kind
        except FmuError:
            raise refused from None
        if offered == interface:
            raise
        hint = "--method cs" if offered == "cs" else "--method rk4 or --method cvode"
        raise FmuError(f"{refused}; use {hint}") from None


def _experiment(description: FmuDescription) -> tuple[float | None, float | None, float | None, float | None]:
    """(startTime, stopTime, stepSize, tolerance) of the FMU's DefaultExperiment, None if absent."""
    experiment = description.model.defaultExperiment

    def number(name: str) -> float | None:
        text = getattr(experiment, name, None) if experiment is not None else None
        try:
            value = float(text) if text is not None else None
        except ValueError:
            return None
        return value if value is not None and math.isfinite(value) else None

    return number("startTime"), number("stopTime"), number("stepSize"), number("tolerance")


def output_times(start: float, stop: float, step: float) -> list[float]:
    """start, start + step, ... up to stop; the last step is shorter if stop is off the grid."""
    span = stop - start
    n = round(span / step)
    if n >= 1 and abs(n * step - span) <= _GRID_TOLERANCE * span:
        return [start + k * step for k in range(n)] + [stop]
    n = math.floor(span / step)
    return [start + k * step for k in range(n + 1)] + [stop]


def _check_times(start: float, stop: float, step: float) -> None:
    if not math.isfinite(stop) or not stop > start:
        raise ConfigError(f"--stop {stop:g}: must come after the start time {start:g}")
    if not math.isfinite(step) or not step > 0.0:
        raise ConfigError(f"--step {step:g}: must be a positive number")


def simulate(
    path: str | Path,
    *,
    stop: float | None = None,
    step: float | None = None,
    method: Method | None = None,
    settings: Mapping[str, float] | None = None,
    rtol: float | None = None,
) -> Simulation:
    """Run the FMU at ``path`` alone from its start time to ``stop``, one row per ``step``.

    ``method`` None takes rk4 for an FMU with model exchange, cs otherwise. ``settings`` holds
    parameters, inputs and start values by the FMU's own names. Every problem is a one-line
    CosimError.
    """
    path = Path(path)
    description = _description(path, method)
    method = method or ("rk4" if description.kind == "me" else "cs")
    start, default_stop, default_step, tolerance = _experiment(description)
    start = 0.0 if start is None else start
    if stop is None:
        stop = default_stop if default_stop is not None and default_stop > start else start + _DEFAULT_STOP
    if step is None:
        step = default_step if default_step is not None and default_step > 0.0 else (stop - start) / _DEFAULT_STEPS
    _check_times(start, stop, step)
    if rtol is not None and not rtol > 0.0:
        raise ConfigError(f"--rtol {rtol:g}: must be a positive number")

    real = description.real_type
    variables = description.model.modelVariables
    inputs = [v.name for v in variables if v.causality == "input" and v.type == real]
    outputs = [v for v in variables if v.causality == "output" and v.type in _NUMERIC and not v.dimensions]
    port_outputs = [v.name for v in outputs if v.type == real]
    by_name = [v.name for v in outputs if v.type != real]

    settings = dict(settings or {})
    parameters: dict[str, float] = {}
    start_values: dict[str, float] = {}
    for name, value in settings.items():
        variable = description.variable(name, "given with --set")
        if variable.causality == "parameter":
            parameters[name] = value
        elif name not in inputs or variable.start is not None:
            start_values[name] = value  # a held input starts at its value too: row 0 shows it
    held = np.array([settings.get(n, _start(description, n)) for n in inputs], dtype=np.float64)

    if rtol is None:
        rtol = tolerance if tolerance is not None and tolerance > 0.0 else _DEFAULT_RTOL
    solver = SolverSettings(method="cvode" if method == "cvode" else "rk4", rtol=rtol)
    times = output_times(start, stop, step)
    rows = np.empty((len(times), 1 + len(outputs)))
    real_columns = [1 + i for i, v in enumerate(outputs) if v.type == real]
    other_columns = [1 + i for i, v in enumerate(outputs) if v.type != real]
    try:
        plant = open_plant(
            path, inputs=inputs, outputs=port_outputs, interface=_INTERFACE[method],
            fmi_version=description.version, solver=solver, parameters=parameters,
            start_values=start_values, start_time=start, instance_name="simulate",
        )
    except CosimError as error:
        raise type(error)(message(error)) from None
    with plant:
        values = plant.outputs()
        for k, t_next in enumerate(times):
            if k:
                values = plant.step(plant.time, t_next - plant.time, held)
            rows[k, 0] = plant.time
            rows[k, real_columns] = values
            rows[k, other_columns] = [float(plant.get_variable(n)) for n in by_name]
    integral = (False, *(v.type != real and not v.type.startswith("Float") for v in outputs))
    return Simulation(path, method, step, ("time", *(v.name for v in outputs)), integral, rows)


def _start(description: FmuDescription, name: str) -> float:
    start = description.variables[name].start
    try:
        return float(start) if start is not None else 0.0
    except ValueError:
        return 0.0


def _cell(value: float, integral: bool) -> str:
    return str(int(value)) if integral else repr(float(value))


def write_csv(simulation: Simulation, out: TextIO) -> None:
    """Every row, full precision (each float written so it reads back to the same bits)."""
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(simulation.columns)
    for row in simulation.rows:
        writer.writerow([_cell(v, i) for v, i in zip(row, simulation.integral)])


def table(simulation: Simulation, shown: int = 11) -> str:
    """A short table: the first and the last row and evenly spaced ones between, 6 digits."""
    rows = simulation.rows
    picked = sorted({round(k) for k in np.linspace(0, len(rows) - 1, min(shown, len(rows)))})
    cells = [list(simulation.columns)]
    for k in picked:
        cells.append([str(int(v)) if i else f"{v:.6g}" for v, i in zip(rows[k], simulation.integral)])
    widths = [max(len(row[c]) for row in cells) for c in range(len(cells[0]))]
    lines = [
        f"{simulation.path}: {simulation.method}, {len(rows) - 1} steps of {simulation.step:g} s "
        f"from t={rows[0, 0]:g} to {rows[-1, 0]:g} s"
    ]
    lines += ["  " + "  ".join(cell.rjust(w) for cell, w in zip(row, widths)) for row in cells]
    if len(picked) < len(rows):
        lines.append(f"({len(picked)} of {len(rows)} rows; --out FILE.csv writes them all)")
    return "\n".join(lines)
