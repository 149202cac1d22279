"""The one merge rule of scenarios (extends, fleet_defaults): mappings merge key by key,
recursively; anything else, lists included, is replaced by the overriding value."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any


def deep_merge(base: Any, override: Any) -> Any:
    """`override` laid over `base`, sharing no mutable part with either."""
    if isinstance(base, Mapping) and isinstance(override, Mapping):
        merged = {key: copy.deepcopy(value) for key, value in base.items()}
        for key, value in override.items():
            merged[key] = deep_merge(merged[key], value) if key in merged else copy.deepcopy(value)
        return merged
    return copy.deepcopy(override)
