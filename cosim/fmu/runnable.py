"""Can this project run an FMU here? Described, loaded and instantiated once through the plant
layer, the way a run opens it, so an FMU that passes fmpy's validation but cannot run (an
unsupported FMI version, no binary for this platform, a binary that will not load, a GUID the
binary refuses) is named before a run or a batch starts.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from cosim.errors import CosimError
from cosim.plant.plant import open_plant

Kind = Literal["me", "cs"]
INTERFACE_NAMES: dict[Kind, str] = {"me": "ModelExchange", "cs": "CoSimulation"}
# the folder the plant layer unpacks an FMU into for one load (gone once the load failed)
_UNPACKED = re.compile(re.escape(tempfile.gettempdir()) + r"/cosim-fmu-[^/\s]+/")


def message(error: CosimError) -> str:
    """An error's message with the throw-away folder the FMU was unpacked into left out, so a
    binary that will not load is named as the archive names it (binaries/<platform>/...)."""
    return _UNPACKED.sub("", str(error))


def reason(error: CosimError, path: Path) -> str:
    """An error's message without the file name it starts with."""
    return message(error).removeprefix(f"{path}: ")


def run_problems(path: str | Path, interfaces: Sequence[Kind], known: Sequence[object] = ()) -> list[str]:
    """One line per reason the FMU at ``path`` cannot run here, for each interface it offers;
    an interface that runs adds nothing. Two interfaces failing alike give one line, and a
    reason that only repeats one of the ``known`` problems (fmpy's findings) gives none."""
    path = Path(path)
    already = [lines[0] for lines in (str(problem).splitlines() for problem in known) if lines]
    if not interfaces:
        return ["cosim cannot run it: it offers neither ModelExchange nor CoSimulation"]
    failing: dict[str, list[str]] = {}
    for kind in interfaces:
        try:
            open_plant(path, inputs=(), outputs=(), interface=kind, instance_name="validate").close()
        except CosimError as error:
            failing.setdefault(reason(error, path), []).append(INTERFACE_NAMES[kind])
    return [
        f"cosim cannot run it as {' or '.join(names)}: {why}"
        for why, names in failing.items()
        if not any(finding in why for finding in already)
    ]
