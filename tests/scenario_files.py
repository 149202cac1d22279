"""Scenario files written and loaded by tests: each test in its own folder (so file names in
messages are short and exact), and the one-line error a bad file gets."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from cosim.config.loading import load_scenario
from cosim.errors import ConfigError

THREE_VESSELS = """\
name: t
vessels:
  - {id: v1, path: {type: circle, radius: 30.0}}
  - {id: v2, path: {type: circle, radius: 40.0}}
  - {id: v3, path: {type: circle, radius: 50.0}}
"""


@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Run every test of a module that imports this fixture in its own directory."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def write(name: str, text: str) -> str:
    path = Path(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return name


def error_of(name: str, text: str | None = None, overrides: tuple[str, ...] = ()) -> str:
    """The ConfigError's message loading `name` (written first when `text` is given): one
    line, no pydantic wording."""
    if text is not None:
        write(name, text)
    with pytest.raises(ConfigError) as caught:
        load_scenario(name, overrides)
    message = str(caught.value)
    assert "\n" not in message and "pydantic" not in message
    return message
