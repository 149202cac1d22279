"""Broken copies of good FMUs, for the tests of what a bad FMU file gets told."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path

Rewrite = Callable[[str, bytes], bytes | None]  # (member name, content) -> new content, None drops it


def rewritten(source: Path, target: Path, rewrite: Rewrite, stored: tuple[str, ...] = ()) -> Path:
    """A copy of ``source`` with each member's content rewritten (None drops it); members
    named in ``stored`` are written uncompressed."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for name in old.namelist():
            content = rewrite(name, old.read(name))
            if content is not None:
                new.writestr(name, content, zipfile.ZIP_STORED if name in stored else zipfile.ZIP_DEFLATED)
    return target


def xml_edit(edit: Callable[[str], str]) -> Rewrite:
    """A rewrite of the model description's text only."""
    return lambda name, content: edit(content.decode()).encode() if name == "modelDescription.xml" else content
