"""The run log: one MCAP file per run, viewable in Foxglove and loadable into numpy arrays."""
