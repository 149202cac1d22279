"""Where cases run: a pool of worker processes on this machine, or a Dask cluster.

Both yield one outcome per task, in completion order; the caller orders the results.

A `WorkerPool` is a process per worker, not per case: its workers are spawned, never forked (a
forked child would inherit whatever FMU libraries and Zenoh sessions the parent has loaded),
all of them as the pool starts; each imports the run's modules once (`worker.prepare_worker`)
and then runs case after case until the pool is closed. A pool may serve one batch after
another (`run_batch(..., pool=pool)`), so that only the first pays for starting it. Cases that
share a worker share nothing else: each is loaded from its file in the working directory of
the process that submitted it, and one that fails (an FMU whose binary will not load included)
leaves the worker as it found it.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from cosim.batch.worker import CaseOutcome, CaseTask, failed, prepare_worker, run_case
from cosim.errors import RunFault

DASK_CONNECT_TIMEOUT = "10s"
WORKER_DIED = (
    "the worker process died while running this case (a crash inside an FMU, or a script"
    " calling run_batch without an `if __name__ == \"__main__\":` guard); the cases running"
    " beside it are marked too: re-run the batch to retry them"
)


class WorkerPool:
    """`workers` spawned processes that run cases until `close()` (or the end of a with-block).

    Not thread-safe: one batch at a time."""

    def __init__(self, workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"a worker pool needs at least one worker, got {workers!r}")
        self.workers = workers
        self._executor: ProcessPoolExecutor | None = None
        self._start()

    def _start(self) -> None:
        self._executor = ProcessPoolExecutor(
            max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=prepare_worker
        )
        # Workers are spawned as calls arrive and none is idle: one call each starts them all
        # now, importing side by side, instead of one by one as the first cases come in.
        for _ in range(self.workers):
            self._executor.submit(os.getpid)

    def run(
        self, tasks: Sequence[CaseTask], function: Callable[[CaseTask], CaseOutcome] = run_case
    ) -> Iterator[CaseOutcome]:
        """The outcome of each task (`function` of it: a module-level function, sent by name), in
        completion order. At most `workers` cases are in flight, so when a worker process dies
        only those few are marked failed; fresh workers then carry on with the rest. A worker is
        given its next case before the outcome of its last one is handed on, so it does not
        wait while the caller records that."""
        if self._executor is None:
            raise RuntimeError("this worker pool is closed")
        pending = list(reversed(tasks))
        in_flight: dict[Future, CaseTask] = {}
        try:
            self._fill(pending, in_flight, function)
            while in_flight:
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                if any(isinstance(future.exception(), BrokenProcessPool) for future in done):
                    done, _ = wait(in_flight)  # the others finish or fail with the pool at once
                outcomes: list[CaseOutcome] = []
                broken = False
                for future in done:
                    task = in_flight.pop(future)
                    try:
                        outcomes.append(future.result())
                    except BrokenProcessPool:
                        broken = True
                        outcomes.append(failed(task.case_id, WORKER_DIED))
                if broken:
                    self._executor.shutdown(wait=True)
                    self._start()
                self._fill(pending, in_flight, function)
                yield from outcomes
        finally:
            for future in in_flight:
                future.cancel()  # cases not started yet; running ones finish in their worker

    def _fill(self, pending: list[CaseTask], in_flight: dict[Future, CaseTask], function: Callable) -> None:
        while pending and len(in_flight) < self.workers:
            task = pending.pop()
            in_flight[self._executor.submit(function, task)] = task

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def run_on_pool(tasks: Sequence[CaseTask], workers: int) -> Iterator[CaseOutcome]:
    """The tasks on a pool of `workers` started for them and closed after them."""
    with WorkerPool(workers) as pool:
        yield from pool.run(tasks)


def run_on_dask(tasks: Sequence[CaseTask], address: str) -> Iterator[CaseOutcome]:
    """The same case function on the Dask cluster whose scheduler is at `address`; a case
    whose worker was lost (Dask's KilledWorker) or that Dask failed is recorded as failed."""
    from distributed import Client, as_completed  # lazy: Dask's client only for a cluster

    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as error:
        raise RunFault(f"--scheduler {address}: cannot reach the Dask scheduler: {error}") from None
    with client:
        futures = client.map(run_case, tasks, pure=False)
        task_of = {future.key: task for future, task in zip(futures, tasks)}
        try:
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as error:  # noqa: BLE001 - the cluster's failure, recorded per case
                    yield failed(task_of[future.key].case_id, f"{type(error).__name__}: {error}")
        finally:
            client.cancel([future for future in futures if not future.done()])
