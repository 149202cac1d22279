"""From YAML files and `--set KEY=VALUE` options to a validated Scenario.

Steps: read the file and, through `extends`, its bases (each relative to the file naming
it; cycles refused); make each file's relative FMU paths absolute against that file's
directory; deep-merge base first; apply the overrides; validate. When validation fails, the
message names the source that supplied the offending key: the override that set it, or the
most derived file that states it.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from cosim.config.fields import KeyPath
from cosim.config.fmu import BUILTIN_PREFIX
from cosim.config.merge import changes_type, deep_merge
from cosim.config.messages import display_path, first_problem, key_path_text, show
from cosim.config.scenario import Scenario
from cosim.config.yaml_io import parse_yaml, read_yaml_file
from cosim.errors import ConfigError


@dataclass(frozen=True)
class _Layer:
    """One scenario file (or mapping) of an extends chain, without its `extends` key."""

    label: str
    data: dict


@dataclass(frozen=True)
class _Override:
    text: str
    path: KeyPath


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """The scenario in YAML file `path`, its extends chain resolved, `overrides`
    ("dotted.key=value", value parsed as YAML; list items by index or vessel id) applied."""
    if isinstance(overrides, str):
        raise TypeError("overrides must be a sequence of 'KEY=VALUE' strings, not one string")
    label = str(path)
    layers = _file_layers(Path(path), label, ())
    return _build(layers, overrides, label)


def scenario_from_mapping(
    data: Mapping[str, Any],
    source: str = "<mapping>",
    base_dir: str | Path | None = None,
    overrides: Sequence[str] = (),
) -> Scenario:
    """A scenario from already-parsed data (batches). `source` names it in errors; relative
    paths (extends, FMU files) are relative to `base_dir`, by default the working directory;
    `overrides` as for `load_scenario`."""
    if isinstance(overrides, str):
        raise TypeError("overrides must be a sequence of 'KEY=VALUE' strings, not one string")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping of scenario keys, got {show(data)}")
    directory = Path(base_dir) if base_dir is not None else Path.cwd()
    layers = _layers(copy.deepcopy(dict(data)), source, directory, ())
    return _build(layers, overrides, source)


def _build(layers: list[_Layer], overrides: Sequence[str], label: str) -> Scenario:
    merged: dict = {}
    for layer in layers:
        merged = deep_merge(merged, layer.data)
    applied = [_apply_override(merged, text, label) for text in overrides]
    _absolutize_fmu_paths(merged, Path.cwd())  # what is still relative came from --set
    try:
        return Scenario.model_validate(merged)
    except ValidationError as error:
        loc, message = first_problem(error)
        raise ConfigError(_where(loc, layers, applied, label) + message) from None


def _file_layers(path: Path, label: str, chain: tuple[tuple[Path, str], ...]) -> list[_Layer]:
    data = read_yaml_file(path, label)
    if data is None:
        raise ConfigError(f"{label}: empty file, expected a mapping of scenario keys")
    if not isinstance(data, dict):
        raise ConfigError(f"{label}: expected a mapping of scenario keys, got {show(data)}")
    return _layers(data, label, path.parent, (*chain, (path.resolve(), label)), label_is_path=True)


def _layers(
    data: dict,
    label: str,
    directory: Path,
    chain: tuple[tuple[Path, str], ...],
    label_is_path: bool = False,
) -> list[_Layer]:
    """The layers of `data` (labelled `label`) and of its bases, base first. A base is named
    in messages relative to the naming file when `label` is that file's path as the user gave
    it, else relative to the working directory."""
    parent = data.pop("extends", None)
    _absolutize_fmu_paths(data, directory)
    own = _Layer(label, data)
    if parent is None:
        return [own]
    if not isinstance(parent, str) or not parent.strip():
        raise ConfigError(
            f"{label}: extends: expected a YAML file name relative to this file, got {show(parent)}"
        )
    base = directory / os.path.expanduser(parent)
    if label_is_path and not os.path.isabs(parent):
        base_label = os.path.normpath(os.path.join(os.path.dirname(label), parent))
    else:
        base_label = display_path(os.path.normpath(base.absolute()))
    resolved = [path for path, _ in chain]
    if base.resolve() in resolved:
        start = resolved.index(base.resolve())
        cycle = [chain_label for _, chain_label in chain[start:]] + [base_label]
        raise ConfigError(f"{label}: extends: cycle {' -> '.join(cycle)}")
    if not base.exists():
        raise ConfigError(f"{label}: extends: file not found: {base_label}")
    return [*_file_layers(base, base_label, chain), own]


def _fmu_sections(data: Any) -> Iterator[dict]:
    """The `fmu` mappings a scenario document states (fleet defaults and vessel entries)."""
    if not isinstance(data, dict):
        return
    defaults = data.get("fleet_defaults")
    if isinstance(defaults, dict) and isinstance(defaults.get("fmu"), dict):
        yield defaults["fmu"]
    vessels = data.get("vessels")
    if isinstance(vessels, list):
        for vessel in vessels:
            if isinstance(vessel, dict) and isinstance(vessel.get("fmu"), dict):
                yield vessel["fmu"]


def _absolutize_fmu_paths(data: Any, directory: Path) -> None:
    """FMU file paths relative to `directory` become absolute (builtin references stay)."""
    for fmu in _fmu_sections(data):
        path = fmu.get("path")
        if isinstance(path, str) and path and not path.startswith(BUILTIN_PREFIX):
            fmu["path"] = os.path.normpath(os.path.join(directory.absolute(), os.path.expanduser(path)))


def _list_index(items: list, segment: str) -> int | None:
    """A list position from an index ("0") or, for vessels, an id ("v2")."""
    if segment.isdigit():
        return int(segment) if int(segment) < len(items) else None
    for index, item in enumerate(items):
        if isinstance(item, dict) and item.get("id") == segment:
            return index
    return None


def _apply_override(merged: dict, text: str, label: str) -> _Override:
    """Set one "dotted.key=value" in `merged`, creating the mappings on the way."""
    where = f"{label}: --set {text}"
    key, separator, raw_value = text.partition("=")
    key = key.strip()
    if not separator or not key:
        raise ConfigError(f"{where}: expected KEY=VALUE, e.g. controller.gains.K2=150")
    segments = key.split(".")
    if not all(segments):
        raise ConfigError(f"{where}: expected a dotted key like controller.gains.K2, got {key!r}")
    value = parse_yaml(raw_value, where, with_line=False)
    node: Any = merged
    path: list[str | int] = []
    for position, segment in enumerate(segments):
        if isinstance(node, list):
            step: str | int | None = _list_index(node, segment)
            if step is None:
                raise ConfigError(
                    f"{where}: {key_path_text(tuple(path))}: expected an index 0..{len(node) - 1}"
                    f" or a vessel id, got {segment!r}"
                )
        elif isinstance(node, dict):
            step = segment
        else:
            raise ConfigError(
                f"{where}: {key_path_text(tuple(path))}: is {show(node)}, which has no key {segment!r}"
            )
        path.append(step)
        if position == len(segments) - 1:
            if step == "type" and isinstance(node, dict) and changes_type(node, {"type": value}):
                node.clear()  # another type of section: the old type's keys go with it
            node[step] = value
        else:
            if isinstance(node, dict) and node.get(step) is None:
                node[step] = {}
            node = node[step]
    return _Override(text, tuple(path))


def _depth(data: Any, loc: KeyPath) -> int:
    """How many steps of `loc` exist in `data`."""
    depth = 0
    for part in loc:
        if (isinstance(data, dict) and part in data) or (isinstance(data, list) and isinstance(part, int) and part < len(data)):
            data = data[part]
        else:
            break
        depth += 1
    return depth


def _where(loc: KeyPath, layers: list[_Layer], overrides: list[_Override], label: str) -> str:
    """"<source>: <key path>: " for the source that supplied the key at `loc`."""
    key = key_path_text(loc)
    key_part = f"{key}: " if key else ""
    for override in reversed(overrides):
        n = min(len(loc), len(override.path))
        if loc and loc[:n] == override.path[:n]:
            return f"{label}: --set {override.text}: {key_part}"
    best, best_depth = layers[-1], -1
    for layer in reversed(layers):
        depth = _depth(layer.data, loc)
        if depth > best_depth:
            best, best_depth = layer, depth
    return f"{best.label}: {key_part}"
