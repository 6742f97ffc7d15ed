"""The workers a sweep runs on: a process pool, a Dask cluster, or this process.

All are a ``concurrent.futures.Executor``; :class:`Pool` holds one and how many runs it
takes at once. Dask (``distributed``) is imported only when a scheduler is asked for.
"""

from __future__ import annotations

import concurrent.futures as cf
import os

from rig.studies.sweep.run import one_line


class InlineExecutor(cf.Executor):
    """Runs each submission at once in this process (``--workers 0``)."""

    def submit(self, fn, *args, **kwargs):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            fut.set_exception(exc)
        return fut


class Pool:
    """The workers: a ``concurrent.futures.Executor`` and how many runs it takes at once (``slots``).

    Parameters
    ----------
    workers : int, optional
        Process-pool size (default: every core); 0: this process. With ``scheduler="local"``
        the LocalCluster's worker count.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``), or ``"local"`` for a LocalCluster.
    """

    def __init__(self, workers=None, scheduler=None):
        self.kind, self.client, self.cluster = "inline", None, None
        if scheduler:
            self._dask(workers, scheduler)
        elif workers == 0:
            self.executor, self.slots = InlineExecutor(), 1
            self.description = "this process"
        else:
            nw = workers or os.cpu_count() or 1
            self.executor = cf.ProcessPoolExecutor(max_workers=nw)
            self.slots, self.kind = nw, "processes"
            self.description = f"process pool of {nw}"

    def _dask(self, workers, scheduler) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise RuntimeError("--scheduler needs Dask: pip install 'dask[distributed]'") from None
        if scheduler == "local":
            nw = workers or os.cpu_count() or 1
            self.cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True, dashboard_address=None)
            self.client = Client(self.cluster)
            self.kind = "dask-local"
        else:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise RuntimeError(f"cannot reach the Dask scheduler {scheduler}: {one_line(exc)}") from None
            self.kind = "dask"
        self.slots = max(1, sum(self.client.nthreads().values()))
        self.executor = self.client.get_executor(pure=False)
        self.description = f"Dask cluster {self.client.scheduler.address} ({self.slots} worker threads)"

    def close(self, cancel=False) -> None:
        """Stop the workers (``cancel``: drop the submissions not started)."""
        if self.client is not None:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        else:
            self.executor.shutdown(wait=True, cancel_futures=cancel)
