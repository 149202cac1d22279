"""A run's figures drawn in processes of their own, started with the run.

Most of what a figure costs is matplotlib's import and the text layout of its axes, not the
lines. One worker process per figure, started when the run starts, imports matplotlib on another
core while the tick loop goes (one worker after the other, so that on two cores their imports
never take the run's core too); once the run hands them its history they draw side by side, so
the run waits for the slowest figure alone.

A worker is a fresh interpreter with the run's `sys.path`: never a fork (over Zenoh the
orchestrator holds network threads a fork would copy), and not multiprocessing's spawn, which
imports the caller's main module again in every worker (a script without a `__main__` guard
would run once more in each). The job and its outcome are pickled over a pipe; a worker is
killed once its figure is drawn or the run ends, so no one waits for its interpreter's exit.
"""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, BinaryIO

from cosim.errors import CosimError

if TYPE_CHECKING:
    from cosim.log.reader import RunLog

Figure = Callable[["RunLog", Path], Path]

_READY = b"+"
# Ctrl-C reaches the whole process group: the run finishes on it and kills its workers, which
# would only print a traceback of their own.
_BOOT = (
    "import json, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); sys.path[:0] = json.loads(sys.argv[1]); "
    "from cosim.figure_worker import serve; serve()"
)


def serve() -> None:
    """A worker's life: import what drawing needs, say so, draw the one job it is sent, send
    back the figure's path or its exception (stdin and stdout are the pipes)."""
    import cosim.figures  # lazy: here, in the worker, never in the run's process
    import cosim.plots  # noqa: F401  # lazy: here, in the worker, never in the run's process

    jobs, results = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # anything a figure prints must not corrupt the results pipe
    results.write(_READY)
    results.flush()
    try:
        figure, log, stem = pickle.load(jobs)
    except EOFError:  # the run ended without figures
        return
    try:
        outcome: tuple[bool, object] = (True, figure(log, stem))
    except Exception as error:  # noqa: BLE001 - whatever a figure raises is the run's to raise
        outcome = (False, error)
    pickle.dump(outcome, results)
    results.flush()


class _Worker:
    """One worker process and its two pipes."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-c", _BOOT, json.dumps(sys.path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE
        )
        self._jobs: BinaryIO = self.process.stdin  # type: ignore[assignment]
        self._results: BinaryIO = self.process.stdout  # type: ignore[assignment]
        self.ready = threading.Event()

    def wait_ready(self) -> None:
        """Read the worker's word that it has loaded matplotlib (or its death): once, by the
        thread that starts the workers."""
        self._results.read(len(_READY))
        self.ready.set()

    def send(self, figure: Figure, log: RunLog, stem: Path) -> None:
        pickle.dump((figure, log, stem), self._jobs)
        self._jobs.flush()

    def result(self) -> Path:
        self.ready.wait()
        try:
            done, value = pickle.load(self._results)
        except EOFError:
            raise CosimError(f"the figure worker exited with status {self.process.wait()} before drawing") from None
        if not done:
            raise value
        return value

    def kill(self) -> None:
        self.process.kill()
        self.process.wait()
        self._jobs.close()
        self._results.close()


class FigureWorkers:
    """`count` worker processes, one per figure of a run, started one after the other in the
    background; use as a context manager."""

    def __init__(self, count: int) -> None:
        self._count = count
        self._workers: list[_Worker] = []
        self._lock = threading.Lock()
        self._all_started = threading.Event()
        if not count:
            self._all_started.set()
        self._closed = False
        threading.Thread(target=self._start_all, name="figure workers", daemon=True).start()

    def _start_all(self) -> None:
        for _ in range(self._count):
            with self._lock:
                if self._closed:
                    return
                worker = _Worker()
                self._workers.append(worker)
            if len(self._workers) == self._count:
                self._all_started.set()
            worker.wait_ready()  # the next one starts once this one has loaded

    def draw(self, figures: Sequence[Figure], log: RunLog, stem: Path) -> list[Path]:
        """Each of `figures` applied to (log, stem) in a worker of its own, all at once; their
        paths in order, an exception of any raised here."""
        self._all_started.wait()
        for worker, figure in zip(self._workers, figures, strict=True):
            worker.send(figure, log, stem)
        return [worker.result() for worker in self._workers]

    def __enter__(self) -> FigureWorkers:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None) -> None:
        with self._lock:
            self._closed = True
            workers = list(self._workers)
        for worker in workers:
            worker.kill()
