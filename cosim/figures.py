"""A run's figure files, one function each: (log, stem) -> the PNG it wrote beside the stem.

The controller types' registry entries list these; figure workers unpickle them by name. The
module is light to import (matplotlib only once a figure is drawn, in `cosim.plots`), so a
worker loads matplotlib and the log's types, not the controller types' scenario schemas.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cosim.log.reader import RunLog


def trajectories(log: RunLog, stem: Path) -> Path:
    """The paper's Fig. 2 (desired paths, trajectories) of any run, at `<stem>-trajectories.png`."""
    from cosim.plots import plot_trajectories  # lazy: matplotlib is 0.3 s of start-up

    return plot_trajectories(log, stem.parent / f"{stem.name}-trajectories.png")


def cpf_errors(log: RunLog, stem: Path) -> Path:
    """The paper's Fig. 3 (cooperation, speed and path errors), at `<stem>-errors.png`."""
    from cosim.plots import plot_cpf_errors  # lazy: matplotlib is 0.3 s of start-up

    return plot_cpf_errors(log, stem.parent / f"{stem.name}-errors.png")


def los_errors(log: RunLog, stem: Path) -> Path:
    """The LOS baseline's cross-track errors beside the formation spread, at `<stem>-errors.png`."""
    from cosim.plots import plot_los_errors  # lazy: matplotlib is 0.3 s of start-up

    return plot_los_errors(log, stem.parent / f"{stem.name}-errors.png")
