"""Reading a batch file into its cases, every problem reported before anything runs.

The batch file and each base scenario are checked here (a base that does not load would
fail every case); what one case's overrides do to its scenario is checked by the case
itself, so one bad case is recorded and does not stop the others.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from cosim.batch.cases import Case, case_id, override_text, sweep_points
from cosim.batch.spec import BASE_AXIS, BatchSpec
from cosim.config.fields import KeyPath
from cosim.config.loading import load_scenario
from cosim.config.messages import first_problem, key_path_text, show
from cosim.config.yaml_io import read_yaml_file
from cosim.errors import ConfigError


@dataclass(frozen=True)
class Batch:
    spec: BatchSpec
    cases: tuple[Case, ...]

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def axes(self) -> list[str]:
        return self.spec.sweep.axes()

    def default_output(self) -> Path:
        """The batch's `output` folder, relative to the working directory."""
        return Path(self.spec.output.format(name=self.spec.name))


def load_batch(path: str | Path, overrides: Sequence[str] = ()) -> Batch:
    """The batch in YAML file `path`; `overrides` ("dotted.key=value") apply to every case
    after the file's own `set` and before the sweep's values."""
    if isinstance(overrides, str):
        raise TypeError("overrides must be a sequence of 'KEY=VALUE' strings, not one string")
    label = str(path)
    spec = _read_spec(Path(path), label)
    common = [_set_override(label, key, value) for key, value in spec.set.items()]
    for text in overrides:
        key, separator, _ = text.partition("=")
        if not separator or not key.strip():
            raise ConfigError(f"{label}: --set {text}: expected KEY=VALUE, e.g. time.duration=5")
        common.append(text)
    _check_sweep_values(spec, label)
    files: dict[str, Path] = {}
    scenario_yaml: dict[str, str] = {}
    for where, name in _base_files(spec):
        if name not in files:
            file = _scenario_file(label, where, name)
            scenario_yaml[name] = load_scenario(file).to_yaml()
            files[name] = file.absolute()
    cases = []
    first_index: dict[str, int] = {}
    for index, point in enumerate(sweep_points(spec.sweep)):
        base = point.get(BASE_AXIS, spec.base)
        case_overrides = tuple(common + [override_text(k, v) for k, v in point.items() if k != BASE_AXIS])
        identity = case_id(scenario_yaml[base], case_overrides)
        if identity in first_index:
            raise ConfigError(
                f"{label}: sweep: cases {first_index[identity]} and {index} are the same run"
                " (same base scenario and overrides)"
            )
        first_index[identity] = index
        cases.append(Case(index, identity, point, files[base], case_overrides))
    return Batch(spec, tuple(cases))


def _read_spec(path: Path, label: str) -> BatchSpec:
    data = read_yaml_file(path, label)
    if data is None:
        raise ConfigError(f"{label}: empty file, expected a mapping of batch keys")
    if not isinstance(data, dict):
        raise ConfigError(f"{label}: expected a mapping of batch keys, got {show(data)}")
    try:
        return BatchSpec.model_validate(data)
    except ValidationError as error:
        loc, message = first_problem(error)
        key = key_path_text(loc)
        raise ConfigError(f"{label}: {key + ': ' if key else ''}{message}") from None


def _set_override(label: str, key: str, value: Any) -> str:
    text = override_text(key, value)
    if text is None:
        raise ConfigError(f"{label}: set.{key}: expected a finite number, text, list or mapping, got {show(value)}")
    return text


def _swept_values(spec: BatchSpec) -> Iterator[tuple[str, KeyPath, Any]]:
    """(axis key, key path, value) of every value the file lists for an axis."""
    sweep = spec.sweep
    for block, axes in (("grid", sweep.grid), ("zip", sweep.zip)):
        for key, values in (axes or {}).items():
            for index, value in enumerate(values):
                yield key, ("sweep", block, key, index), value
    for key, distribution in (sweep.random.axes if sweep.random else {}).items():
        for index, value in enumerate(distribution.choice or ()):
            yield key, ("sweep", "random", "axes", key, "choice", index), value


def _check_sweep_values(spec: BatchSpec, label: str) -> None:
    for _, loc, value in _swept_values(spec):
        if override_text("key", value) is None:
            raise ConfigError(
                f"{label}: {key_path_text(loc)}: expected a finite number, text, list or mapping,"
                f" got {show(value)}"
            )


def _base_files(spec: BatchSpec) -> Iterator[tuple[KeyPath, str]]:
    """(key path, file name as written) of every base scenario the batch names."""
    if spec.base is not None:
        yield ("base",), spec.base
    for key, loc, value in _swept_values(spec):
        if key == BASE_AXIS:
            yield loc, value


def _scenario_file(label: str, where: KeyPath, name: str) -> Path:
    """A base scenario named relative to the batch file `label`, as a path the user
    recognises (relative to the working directory when the batch file was named so)."""
    file = Path(os.path.normpath(os.path.join(os.path.dirname(label), os.path.expanduser(name))))
    if not file.is_file():
        raise ConfigError(f"{label}: {key_path_text(where)}: file not found: {file}")
    return file
