"""`python -m cosim` is the `cosim` command (how agent processes are spawned)."""

from cosim.cli import entry

entry()
