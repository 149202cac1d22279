"""Pydantic's validation errors as the one-line messages a scenario author reads.

A pydantic error has a location tuple (keys and list indices), a type and the offending
input; here it becomes a key path such as ``vessels[1].path`` and a sentence such as
"expected a number > 0, got -3". No pydantic wording or URL reaches the user.
"""

from __future__ import annotations

import math
import os
from typing import Any

from pydantic import ValidationError

from cosim.config.fields import KeyPath

_EXPECTED = {
    "float_type": "a number",
    "float_parsing": "a number",
    "finite_number": "a finite number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "a string",
    "list_type": "a list",
    "tuple_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
}
_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
_BOUND_KEYS = {"greater_than": "gt", "greater_than_equal": "ge", "less_than": "lt", "less_than_equal": "le"}


def display_path(path: str) -> str:
    """A path as short as it can be said: relative to the working directory when inside it."""
    relative = os.path.relpath(path)
    return path if relative.startswith("..") else relative


def key_path_text(loc: KeyPath) -> str:
    """('vessels', 1, 'path') -> 'vessels[1].path'."""
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text


def show(value: Any, limit: int = 60) -> str:
    """A value as the YAML author would recognise it (null, true, 'text', [1, 2])."""
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float) and not math.isfinite(value):
        text = ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show(item, limit) for item in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{key}: {show(item, limit)}" for key, item in value.items()) + "}"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe(error: dict[str, Any]) -> tuple[KeyPath, str]:
    """(key path, message) of one pydantic error."""
    kind = error["type"]
    loc: KeyPath = tuple(error["loc"])
    ctx = error.get("ctx") or {}
    given = error.get("input")
    if kind == "cosim_expected":
        return loc, f"expected {ctx['what']}, got {show(given)}"
    if kind == "cosim_located":
        return loc + tuple(ctx["at"]), ctx["message"]
    if kind == "cosim_unknown_key":
        return (*loc, show(ctx["key"]) if not isinstance(ctx["key"], str) else ctx["key"]), ctx["message"]
    if kind == "missing":
        return loc, "required key is missing"
    if kind == "extra_forbidden":
        return loc, "unknown key"
    if kind in _EXPECTED:
        return loc, f"expected {_EXPECTED[kind]}, got {show(given)}"
    if kind in _BOUNDS:
        bound = ctx[_BOUND_KEYS[kind]]
        return loc, f"expected a number {_BOUNDS[kind]} {bound:g}, got {show(given)}"
    if kind == "literal_error":
        return loc, f"expected {ctx['expected']}, got {show(given)}"
    message = str(error.get("msg", kind))
    return loc, f"{message[:1].lower()}{message[1:]}, got {show(given)}"


def first_problem(error: ValidationError) -> tuple[KeyPath, str]:
    """The first error pydantic found (in the order of the schema's keys)."""
    return describe(error.errors(include_url=False)[0])
