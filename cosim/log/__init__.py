"""The run log: one MCAP file per run, viewable in Foxglove and loadable into numpy arrays."""

from cosim.log.reader import RunLog, load_run
from cosim.log.writer import RunLogWriter, finish_on_signals

__all__ = ["RunLog", "RunLogWriter", "finish_on_signals", "load_run"]
