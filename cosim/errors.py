"""Errors a user can cause. The CLI prints them as one line, without a traceback."""


class CosimError(Exception):
    """Base of every error caused by user input (files, configuration, FMUs, faults of a run)."""


class FmuError(CosimError):
    """An FMU on disk is unusable, does not match the request, or failed while running."""


class ConfigError(CosimError):
    """A scenario or batch file is invalid."""


class RunFault(CosimError):
    """A run ended early because a part of it failed (a dead or silent agent, a lost orchestrator)."""
