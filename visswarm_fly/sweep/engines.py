"""Where a sweep's runs execute: `local` processes, or a Dask distributed cluster.

Both take the same `worker.Task`s and yield `worker.Result`s as runs finish (in any order;
the caller sorts). `local` is a pool of spawned processes on this machine (`--workers`,
default: the cores), each with one numba thread. `dask` connects to the scheduler at
`--address` or $DASK_SCHEDULER_ADDRESS, or starts a LocalCluster of `--workers` processes
with one thread each; Dask is an optional extra (`pip install 'visswarm-fly[dask]'`),
imported only here. Ray is not supported: one distributed engine is enough, and Dask's
scheduler and workers are plain `pip` packages with a two-command cluster setup.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import uuid
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TYPE_CHECKING

from visswarm_fly.errors import InputError
from visswarm_fly.sweep.worker import Result, Task, one_numba_thread, run_one, stop_on_interrupt

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

ENGINES = ("local", "dask", "ray")
ADDRESS_VARIABLE = "DASK_SCHEDULER_ADDRESS"  # Dask's own: dask.config "scheduler-address"
CONNECT_TIMEOUT_S = 30.0


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _local_worker() -> None:
    """A local worker: one numba thread; Ctrl-C (sent to the whole process group) ends a
    run in progress at its next tick (the simulator's own handler), and no queued run
    starts after it (`worker.stop_on_interrupt`)."""
    stop_on_interrupt()
    one_numba_thread()


def run_local(tasks: Sequence[Task], workers: int) -> Iterator[Result]:
    """The runs in `workers` spawned processes of this machine."""
    if not tasks:
        return
    context = multiprocessing.get_context("spawn")  # no numba/thread state copied by fork
    with ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)), mp_context=context, initializer=_local_worker
    ) as pool:
        futures = [pool.submit(run_one, task) for task in tasks]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            for future in futures:
                future.cancel()


def _require_dask() -> None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError(
            "--engine dask: Dask is not installed: pip install 'visswarm-fly[dask]'"
        ) from None


def _dask_client(address: str | None, workers: int) -> tuple[Client, LocalCluster | None]:
    from distributed import Client, LocalCluster

    address = address or os.environ.get(ADDRESS_VARIABLE) or None
    if address is None:
        # Its workers' logs at CRITICAL only: at close, a worker's heartbeat in flight when
        # the scheduler goes logs an ERROR with a traceback (distributed's teardown race);
        # a run's own failure reaches the sweep as its future's exception, not as a log.
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.CRITICAL, env={"NUMBA_NUM_THREADS": "1"},
        )
        return Client(cluster), cluster
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S), None
    except (OSError, TimeoutError, ValueError) as error:
        raise InputError(
            f"--address: cannot reach the Dask scheduler at {address}: {error}"
        ) from None


def run_dask(tasks: Sequence[Task], workers: int, address: str | None) -> Iterator[Result]:
    """The runs on a Dask cluster (its scheduler at `address`, else a LocalCluster)."""
    if not tasks:
        return
    client, cluster = _dask_client(address, workers)
    token = uuid.uuid4().hex[:8]  # this sweep's task keys: another sweep on the cluster has others
    from distributed import as_completed as dask_completed

    try:
        futures = client.map(
            run_one, list(tasks), key=[f"{task.run_id}-{token}" for task in tasks], pure=False
        )
        try:
            for future in dask_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def check_engine(engine: str, address: str | None) -> None:
    """InputError (one line) for an engine that cannot run here, before anything runs."""
    if engine == "local" and address is not None:
        raise InputError("--address: only for --engine dask (local runs on this machine)")
    if engine == "dask":
        _require_dask()
    elif engine == "ray":
        raise InputError(
            "--engine ray: not supported; the distributed engine is Dask: --engine dask "
            "(pip install 'visswarm-fly[dask]')"
        )
    elif engine != "local":
        raise InputError(f"--engine: must be one of {', '.join(ENGINES)}, got {engine}")


def run_tasks(
    engine: str, tasks: Sequence[Task], workers: int, address: str | None
) -> Iterator[Result]:
    """The results of `tasks` on `engine` ("local", "dask"; others: InputError)."""
    check_engine(engine, address)
    if engine == "dask":
        return run_dask(tasks, workers, address)
    return run_local(tasks, workers)


__all__ = ["ENGINES", "check_engine", "default_workers", "run_tasks"]
