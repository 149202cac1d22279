"""The one merge rule of scenarios (extends, fleet_defaults): mappings merge key by key,
recursively; anything else, lists included, is replaced by the overriding value. A mapping
that names another `type` than the one it overrides (a controller, a path) is a different kind
of section and replaces it whole: none of the old type's keys would mean anything to it."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any


def deep_merge(base: Any, override: Any) -> Any:
    """`override` laid over `base`, sharing no mutable part with either."""
    if isinstance(base, Mapping) and isinstance(override, Mapping) and not changes_type(base, override):
        merged = {key: copy.deepcopy(value) for key, value in base.items()}
        for key, value in override.items():
            merged[key] = deep_merge(merged[key], value) if key in merged else copy.deepcopy(value)
        return merged
    return copy.deepcopy(override)


def changes_type(base: Mapping[str, Any], override: Mapping[str, Any]) -> bool:
    return "type" in base and "type" in override and base["type"] != override["type"]
