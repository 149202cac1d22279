"""The FMU's own log messages: kept per instance (the recent ones) for error reports, and
forwarded to Python logging at debug level.

FMI 1 and FMI 2 loggers are C-variadic, which ctypes cannot receive; fmpy's native proxy
formats the message first but holds a single process-wide target, so every FMI 1 and FMI 2
instance gets a module-level callback here that calls one router: by componentEnvironment to an
FMI 2 instance's log; FMI 1 has no environment and passes the instance pointer itself, which is
known once instantiate returned it (until then, messages go to the instance being instantiated).
"""

from __future__ import annotations

import itertools
import logging
import threading
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from ctypes import byref, c_void_p

from fmpy import calloc, free
from fmpy.fmi1 import (
    fmi1CallbackAllocateMemoryTYPE,
    fmi1CallbackFreeMemoryTYPE,
    fmi1CallbackFunctions,
    fmi1CallbackLoggerTYPE,
)
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_LOGGER = logging.getLogger("cosim.plant.fmu")
_RECENT = 32


def status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


def _text(raw: bytes | None) -> str:
    return raw.decode("utf-8", errors="replace") if raw else ""


class FmuLog:
    """Recent messages of one FMU instance."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.recent: deque[tuple[int, str, str]] = deque(maxlen=_RECENT)

    def record(self, status: int, category: bytes | None, message: bytes | None) -> None:
        entry = (status, _text(category), _text(message))
        self.recent.append(entry)
        _LOGGER.debug("%s [%s] %s: %s", self.label, status_name(status), entry[1], entry[2])

    def last_message(self) -> str | None:
        return self.recent[-1][2] if self.recent else None


_fmi2_logs: dict[int, FmuLog] = {}
_fmi2_keys = itertools.count(1)
_fmi1_logs: dict[int, FmuLog] = {}  # instance pointer -> log
_fmi1_instantiating: list[FmuLog] = []  # the FMI 1 instance being instantiated, if any
_fmi1_instantiate_lock = threading.Lock()


def _fmi2_route(environment, instance_name, status, category, message) -> None:
    key = environment or 0
    log = _fmi2_logs.get(key) or _fmi1_logs.get(key) or (_fmi1_instantiating[0] if _fmi1_instantiating else None)
    if log is not None:
        log.record(status, category, message)
    else:  # an FMI 2 instance not made by this module (fmpy's own default callbacks)
        _LOGGER.debug("%s [%s] %s", _text(instance_name), status_name(status), _text(message))


_fmi2_logger = fmi2CallbackLoggerTYPE(_fmi2_route)
_allocate = fmi2CallbackAllocateMemoryTYPE(calloc)
_free = fmi2CallbackFreeMemoryTYPE(free)


class Fmi2Callbacks:
    """The callback struct one FMI 2 instance is given; ``release`` when the instance is freed."""

    def __init__(self, log: FmuLog) -> None:
        self.key = next(_fmi2_keys)
        self.struct = fmi2CallbackFunctions()
        self.struct.logger = _fmi2_logger
        self.struct.allocateMemory = _allocate
        self.struct.freeMemory = _free
        self.struct.componentEnvironment = c_void_p(self.key)
        # (re)point fmpy's process-wide proxy at our router, in case fmpy was used in between
        addLoggerProxy(byref(self.struct))
        _fmi2_logs[self.key] = log

    def release(self) -> None:
        _fmi2_logs.pop(self.key, None)


# the same router behind a thunk of FMI 1's type: whichever struct last set fmpy's proxy, it lands there
_fmi1_logger = fmi1CallbackLoggerTYPE(_fmi2_route)
_fmi1_allocate = fmi1CallbackAllocateMemoryTYPE(calloc)
_fmi1_free = fmi1CallbackFreeMemoryTYPE(free)


class Fmi1Callbacks:
    """The callback struct one FMI 1 instance is given (passed by value; Model Exchange reads
    its first three members). Instantiate inside ``instantiating()``, then ``bind`` the instance
    pointer; ``release`` when the instance is freed."""

    def __init__(self, log: FmuLog) -> None:
        self.log = log
        self.component: int | None = None
        self.struct = fmi1CallbackFunctions()
        self.struct.logger = _fmi1_logger
        self.struct.allocateMemory = _fmi1_allocate
        self.struct.freeMemory = _fmi1_free
        self.struct.stepFinished = None
        addLoggerProxy(byref(self.struct))

    @contextmanager
    def instantiating(self) -> Iterator[None]:
        with _fmi1_instantiate_lock:
            _fmi1_instantiating.append(self.log)
            try:
                yield
            finally:
                _fmi1_instantiating.clear()

    def bind(self, component: int | None) -> None:
        if component:
            self.component = component
            _fmi1_logs[component] = self.log

    def release(self) -> None:
        if self.component is not None:
            _fmi1_logs.pop(self.component, None)
            self.component = None


def fmi3_logger(log: FmuLog):
    """A Python callable for fmpy's FMI 3 instantiate(logMessage=...)."""

    def log_message(environment, status, category, message) -> None:
        log.record(status, category, message)

    return log_message
