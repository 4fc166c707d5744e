"""The workspace check's rounds on a Dask cluster (Merlet §6.4: a master
keeps the box list and sends boxes to workers, each running a bounded
number of iterations and returning boxes and findings).

Dask ``distributed`` runs the tasks; nothing here schedules anything. Each
round's :func:`~.search.explore` tasks go out with ``Client.map`` and come
back with ``Client.gather`` in submission order, so the master merges them
exactly as it does in-process: the verdict, the witness and the proof do not
depend on the number of workers. A task is a pure function of its inputs;
when a worker is lost, the scheduler runs its tasks again elsewhere and the
same results come back (none is lost or counted twice, since only gathered
results are merged).

- ``cluster(workers=N)`` starts a ``LocalCluster`` of N single-threaded
  worker processes;
- ``cluster(scheduler="tcp://HOST:PORT")`` joins a running cluster (started
  with ``dask scheduler`` and ``dask worker``; every worker needs
  gough_dk_ros installed).
"""

from __future__ import annotations

import contextlib
from typing import Any, Callable, Iterator, Sequence

from ..errors import InputError

__all__ = ["cluster", "dask_mapper"]


def _run_bundle(fn: Callable, bundle: Sequence[tuple]) -> list:
    return [fn(*a) for a in bundle]


def dask_mapper(client: Any, bundles_per_worker: int = 4) -> Callable[[Callable, Sequence[tuple]], list]:
    """A ``mapper`` for :func:`~.search.run` that runs the tasks on ``client``.

    A round's tasks go out in ``bundles_per_worker`` bundles a worker (task
    ``i`` in bundle ``i mod n``, so that neighbouring, similar boxes spread
    out): Dask's per-task cost is then paid a few times a round, not once a
    task. Each task's result is the same in any bundle, and the results are
    put back in task order, so the bundling changes no verdict."""
    def mapper(fn: Callable, args: Sequence[tuple]) -> list:
        if not args:
            return []
        n = max(1, min(len(args), bundles_per_worker * max(1, len(client.scheduler_info().get("workers", {})))))
        bundles = [list(args[i::n]) for i in range(n)]
        results = client.gather(client.map(_run_bundle, [fn] * n, bundles, pure=False))
        out: list = [None] * len(args)
        for i, res in enumerate(results):
            out[i::n] = res
        return out

    return mapper


@contextlib.contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None, timeout_s: float = 30.0) -> Iterator[Any]:
    """A Dask ``Client``: on a new ``LocalCluster`` of ``workers`` processes,
    or connected to ``scheduler``. Closed on exit."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("the Dask scale-out needs distributed: pip install 'gough_dk_ros[dask]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (ValueError, TypeError, OSError) as exc:  # a malformed address; none answering in time
            raise InputError(f"--scheduler {scheduler!r}: cannot connect ({exc}); expected a running Dask "
                             "scheduler's address, like tcp://HOST:8786") from None
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    # the workers' statistical profiler interrupts the computing thread every 10 ms: off
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        local = LocalCluster(n_workers=int(workers or 1), threads_per_worker=1, processes=True, dashboard_address=None,
                             silence_logs=40)
    client = Client(local, timeout=timeout_s)
    try:
        yield client
    finally:
        client.close()
        local.close()
