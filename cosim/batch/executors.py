"""Where cases run: a process pool on this machine, or a Dask cluster.

Both yield one outcome per task, in completion order; the caller orders the results.
Pool workers are spawned, never forked: a forked child would inherit whatever FMU
libraries and Zenoh sessions the parent has loaded.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from cosim.batch.worker import CaseOutcome, CaseTask, failed, run_case
from cosim.errors import RunFault

DASK_CONNECT_TIMEOUT = "10s"
WORKER_DIED = (
    "the worker process died while running this case (a crash inside an FMU, or a script"
    " calling run_batch without an `if __name__ == \"__main__\":` guard); the cases running"
    " beside it are marked too: re-run the batch to retry them"
)


def run_on_pool(tasks: Sequence[CaseTask], workers: int) -> Iterator[CaseOutcome]:
    """At most `workers` cases in flight, so when a worker process dies only those few
    are marked failed; a fresh pool then carries on with the rest."""
    pending = list(reversed(tasks))
    context = multiprocessing.get_context("spawn")
    while pending:
        broken = False
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            in_flight: dict[Future, CaseTask] = {}
            try:
                while pending or in_flight:
                    while pending and len(in_flight) < workers and not broken:
                        task = pending.pop()
                        in_flight[pool.submit(run_case, task)] = task
                    if not in_flight:
                        break
                    done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                    for future in done:
                        task = in_flight.pop(future)
                        try:
                            yield future.result()
                        except BrokenProcessPool:
                            broken = True
                            yield failed(task.case_id, WORKER_DIED)
            except BaseException:
                for future in in_flight:
                    future.cancel()
                raise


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
