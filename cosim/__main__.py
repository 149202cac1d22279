"""`python -m cosim` is the `cosim` command (how agent processes are spawned)."""

import sys

from cosim.cli import main

sys.exit(main())
