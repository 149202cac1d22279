"""Reading and writing scenario YAML.

The reader differs from `yaml.safe_load` in two ways that matter for hand-written scenarios:
a key given twice in one mapping is an error (PyYAML silently keeps the last one), and
exponent floats without a dot (`1e-3`) are numbers, as in YAML 1.2, not strings.
Every failure becomes a one-line ConfigError naming the file and, for syntax errors, the line.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from cosim.errors import ConfigError

_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")
_MERGE_TAG = "tag:yaml.org,2002:merge"


class _ScenarioLoader(yaml.SafeLoader):
    """SafeLoader with duplicate-key detection and YAML 1.2 exponent floats."""


_ScenarioLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789.")
)


def _construct_unique_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict:
    """A mapping whose explicit keys are distinct (keys merged in with `<<` may be overridden)."""
    explicit: set = set()
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:
            continue
        key = loader.construct_object(key_node, deep=True)
        if key in explicit:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        explicit.add(key)
    return loader.construct_mapping(node, deep=True)


_ScenarioLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def _describe_yaml_error(error: yaml.YAMLError, with_line: bool) -> str:
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    if mark is None or not with_line:
        return f"invalid YAML: {problem}"
    return f"line {mark.line + 1}: invalid YAML: {problem}"


def parse_yaml(text: str, label: str, with_line: bool = True) -> Any:
    """Parse YAML text; errors are prefixed with `label` (a file name or a --set option) and,
    for a file, the line of the problem."""
    try:
        return yaml.load(text, Loader=_ScenarioLoader)
    except yaml.YAMLError as error:
        raise ConfigError(f"{label}: {_describe_yaml_error(error, with_line)}") from None


def read_yaml_file(path: Path, label: str) -> Any:
    """The parsed content of a YAML file, `label` being how the user named it."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{label}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{label}: is a directory, expected a YAML file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{label}: cannot read: not UTF-8 text") from None
    except OSError as error:
        raise ConfigError(f"{label}: cannot read: {error.strerror}") from None
    return parse_yaml(text, label)


class _ScenarioDumper(yaml.SafeDumper):
    """Block style for mappings, flow style for short lists of scalars (points, diagonals)."""

    def represent_list(self, data: list) -> yaml.SequenceNode:
        flat = all(isinstance(item, (int, float, str, bool)) or item is None for item in data)
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat)


_ScenarioDumper.add_representer(list, _ScenarioDumper.represent_list)
# so that strings the loader would read as exponent floats ('1e3') are written quoted
_ScenarioDumper.add_implicit_resolver(
    "tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789.")
)


def dump_yaml(data: Any) -> str:
    """YAML that `parse_yaml` reads back to equal data (floats are written with repr)."""
    return yaml.dump(data, Dumper=_ScenarioDumper, sort_keys=False, allow_unicode=True, width=100)
