"""From sweep axes to cases: the points of the sweep, each case's overrides and its id.

A case id is a hash of what the case runs (its base scenario, fully resolved, and its
overrides), not of its position, so resuming a batch whose file grew new axis values
skips exactly the cases already run.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosim.batch.spec import RandomBlock, Sweep
from cosim.config.fields import is_number

CASE_ID_LENGTH = 16


@dataclass(frozen=True)
class Case:
    index: int  # position in the batch: the row order of the results table
    case_id: str
    params: Mapping[str, Any]  # axis key -> value, as the batch file states or draws it
    scenario_file: Path  # absolute
    overrides: tuple[str, ...]  # "dotted.key=value", applied in order to scenario_file


def _axis_seed(key: str) -> int:
    """A stream number for one axis that does not depend on Python's string hashing."""
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "big")


def random_points(block: RandomBlock) -> list[dict[str, Any]]:
    drawn = {
        key: distribution.draw(np.random.default_rng([block.seed, _axis_seed(key)]), block.count)
        for key, distribution in block.axes.items()
    }
    return [{key: values[i] for key, values in drawn.items()} for i in range(block.count)]


def sweep_points(sweep: Sweep) -> list[dict[str, Any]]:
    """Every point of the sweep: grid (last key varying fastest) x zip x random; a sweep
    without axes has one point, the base scenario itself."""
    blocks: list[list[dict[str, Any]]] = []
    if sweep.grid is not None:
        keys = list(sweep.grid)
        blocks.append([dict(zip(keys, combo)) for combo in itertools.product(*sweep.grid.values())])
    if sweep.zip is not None:
        length = len(next(iter(sweep.zip.values())))
        blocks.append([{key: values[i] for key, values in sweep.zip.items()} for i in range(length)])
    if sweep.random is not None:
        blocks.append(random_points(sweep.random))
    return [{key: value for part in combo for key, value in part.items()} for combo in itertools.product(*blocks)]


def _plain(value: Any) -> bool:
    if value is None or isinstance(value, (bool, str, int)):
        return True
    if isinstance(value, float):
        return is_number(value)
    if isinstance(value, list):
        return all(_plain(item) for item in value)
    if isinstance(value, dict):
        return all(isinstance(key, str) and _plain(item) for key, item in value.items())
    return False


def override_text(key: str, value: Any) -> str | None:
    """"key=value" that the scenario loader parses back to the same value (JSON is YAML,
    and floats keep every digit); None for a value `--set` cannot carry (.inf, dates)."""
    return f"{key}={json.dumps(value)}" if _plain(value) else None


def case_id(resolved_base_yaml: str, overrides: tuple[str, ...]) -> str:
    digest = hashlib.sha256()
    digest.update(resolved_base_yaml.encode())
    for text in overrides:
        digest.update(b"\0" + text.encode())
    return digest.hexdigest()[:CASE_ID_LENGTH]
