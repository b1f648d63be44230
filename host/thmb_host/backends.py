"""Where a campaign's tasks run: the local process pool (default) or a Dask distributed cluster.

Both take ``(index, task)`` pairs (a list, or any iterable with their count ``n``: a campaign's tasks are built one
batch at a time, never all at once) and a picklable function ``fn(list of tasks) -> list of results``, send the
tasks in batches (one pickled call per batch, so the per-call overhead of either back end is spread over several
runs; batches shrink towards the end so that no worker idles long on the last ones), keep a bounded number of
batches in flight, and report every finished task once through ``on_done(index, result, worker)`` in the order
they finish. Tasks are plain data (scenarios, numbers): no C object
is ever pickled; each worker process loads libthmb.so and the plant itself when its first task runs.

* :class:`LocalPool`: ``concurrent.futures.ProcessPoolExecutor`` over fork()ed workers on this machine. Workers die
  with the driver (``PR_SET_PDEATHSIG``). A worker lost mid-batch (killed, crashed) breaks the pool: the batches
  that had not finished are sent again to a fresh pool, at most ``retries`` times in a row without progress.
* :class:`DaskBackend`: ``distributed.Client`` on an existing scheduler (``scheduler="tcp://host:8786"``) or on a
  ``LocalCluster`` of ``workers`` single-threaded worker processes. Dask itself re-runs the tasks of a lost worker
  elsewhere (up to its ``distributed.scheduler.allowed-failures``); a batch that still fails is left unfinished.

Unfinished tasks are never reported as done: :meth:`run` returns the indices that could not be run, and a
campaign with any is incomplete (``campaign --resume DIR`` runs them).
"""
from __future__ import annotations

import itertools
import os
import socket
import sys
from collections import deque


def batch_size(n: int, workers: int, cap: int = 8) -> int:
    """Tasks per batch with n tasks left: about 8 batches per worker, at most ``cap`` tasks (so progress and chunks
    stay fine), at least 1."""
    return max(1, min(cap, n // max(1, 8 * workers)))


class Feed:
    """The batches of a run, cut from the (index, task) iterable as they are sent (guided: batch_size of the
    tasks left), with the batches to send again (a lost worker's) first."""

    def __init__(self, items, workers: int, n: int | None = None, size: int | None = None):
        self.left = len(items) if n is None else int(n)
        self._it = iter(items)
        self.workers, self.size = workers, size
        self.again: deque = deque()

    def __bool__(self) -> bool:
        return bool(self.again) or self.left > 0

    def take(self) -> list | None:
        if self.again:
            return self.again.popleft()
        b = list(itertools.islice(self._it, self.size or batch_size(self.left, self.workers)))
        self.left = self.left - len(b) if b else 0
        return b or None

    def max_batches(self) -> int:
        """At most this many batches are left (so a pool starts no more workers than it can use)."""
        return len(self.again) + (-(-self.left // self.size) if self.size else self.left)

    def put_back(self, b: list) -> None:
        self.again.appendleft(b)

    def rest(self) -> list:
        """The indices of everything not sent (for the report of what could not be run)."""
        out = [i for b in self.again for i, _ in b] + [i for i, _ in self._it]
        self.again.clear()
        self.left = 0
        return out


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _call(fn, batch):
    """Runs one batch in a worker: [(index, result, worker id)]."""
    wid = worker_id()
    return [(i, r, wid) for i, r in zip([b[0] for b in batch], fn([b[1] for b in batch]))]


def _die_with_parent() -> None:
    """Worker initializer: the kernel kills this process when the driver dies (Linux prctl PR_SET_PDEATHSIG)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
        if os.getppid() == 1:          # the driver died before prctl took effect
            os._exit(1)


class LocalPool:
    """Process pool on this machine (``workers`` processes, default all cores)."""

    name = "local"

    def __init__(self, workers: int | None = None, retries: int = 3):
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.retries = retries
        self.pool_restarts = 0

    def describe(self) -> dict:
        return {"backend": "local", "workers": self.workers, "pool_restarts": self.pool_restarts}

    def run(self, fn, items, on_done, batch: int | None = None, n: int | None = None) -> list:
        feed = Feed(items, self.workers, n, batch)
        if self.workers == 1:
            while feed:
                b = feed.take()
                if b is None:
                    break
                for i, r, w in _call(fn, b):
                    on_done(i, r, w)
            return []
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        failures = 0
        while feed:
            progressed = False
            ex = ProcessPoolExecutor(max_workers=max(1, min(self.workers, feed.max_batches())),
                                     mp_context=mp.get_context("fork"), initializer=_die_with_parent)
            inflight = {}
            broken = False
            try:
                while (feed or inflight) and not broken:
                    while feed and len(inflight) < 2 * self.workers:
                        b = feed.take()
                        if b is None:
                            break
                        try:
                            inflight[ex.submit(_call, fn, b)] = b
                        except BrokenProcessPool:
                            feed.put_back(b)
                            broken = True
                            break
                    if not inflight:
                        break
                    done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                    for f in done:
                        b = inflight.pop(f)
                        try:
                            res = f.result()
                        except BrokenProcessPool:
                            feed.put_back(b)
                            broken = True
                            continue
                        for i, r, w in res:
                            on_done(i, r, w)
                        progressed = True
            finally:
                for f, b in inflight.items():          # not finished: run again in the next pool
                    if f.done() and not f.cancelled() and f.exception() is None:
                        for i, r, w in f.result():
                            on_done(i, r, w)
                    else:
                        feed.put_back(b)
                ex.shutdown(wait=True, cancel_futures=True)
            if broken:
                self.pool_restarts += 1
                failures = 0 if progressed else failures + 1
                if failures > self.retries:
                    break
                sys.stderr.write(f"thmb-harness: a worker process was lost; {sum(len(b) for b in feed.again)} "
                                 "tasks sent again to a fresh pool\n")
        return feed.rest()


#: Dask settings for campaign clusters: no statistical profiler, no GIL sampling, a slower system monitor, event
#: loop health checks every 1 s instead of 20 ms and memory checks every 1 s instead of 100 ms in each of the
#: scheduler, nannies and workers, no work stealing (at most two batches per worker are queued anyway). An idle
#: LocalCluster of 2 workers took 8 % of a core with the first three settings only, 1.7 % with all of them.
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.gil.enabled": False,
                 "distributed.admin.system-monitor.interval": "2s", "distributed.admin.tick.interval": "1s",
                 "distributed.worker.memory.monitor-interval": "1s", "distributed.scheduler.work-stealing": False}


class DaskBackend:
    """A Dask distributed cluster: ``scheduler`` address, or a LocalCluster of ``workers`` processes."""

    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        if scheduler is None and not workers:
            workers = os.cpu_count() or 1
        self.scheduler, self.n_local = scheduler, workers
        self.client = self.cluster = None
        self.workers = 0

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def start(self) -> None:
        import logging

        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError as e:           # pragma: no cover - pinned in requirements.txt
            raise RuntimeError(f"--backend dask needs dask.distributed ({e})") from None
        logging.getLogger("distributed").setLevel(logging.ERROR)
        # the workers' sampling profiler (every 10 ms) and GIL monitor (1 ms) cost CPU that the runs need; a
        # LocalCluster's nannies hand this configuration to their workers (workers of a cluster of your own take
        # it from their own dask configuration: docs/campaigns.md)
        dask.config.set(QUIET_WORKERS)
        if self.scheduler:
            self.client = Client(self.scheduler, timeout="30s")
        else:
            self.cluster = LocalCluster(n_workers=int(self.n_local), threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})) or int(self.n_local or 1))

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def describe(self) -> dict:
        return {"backend": "dask", "scheduler": self.scheduler or "LocalCluster", "workers": self.workers}

    def run(self, fn, items, on_done, batch: int | None = None, n: int | None = None) -> list:
        from distributed import as_completed

        if self.client is None:
            self.start()
        feed = Feed(items, self.workers, n, batch)
        failed = []
        ac = as_completed()
        fut_batch = {}

        def submit():
            b = feed.take()
            if b is None:
                return
            f = self.client.submit(_call, fn, b, pure=False)
            fut_batch[f.key] = b
            ac.add(f)

        for _ in range(2 * self.workers):
            submit()
        for f in ac:
            b = fut_batch.pop(f.key)
            try:
                res = f.result()
            except Exception as e:  # noqa: BLE001 - KilledWorker and the like: the batch stays unfinished
                sys.stderr.write(f"thmb-harness: dask: a batch of {len(b)} tasks failed ({type(e).__name__}: {e})\n")
                failed += [i for i, _ in b]
                res = []
            for i, r, w in res:
                on_done(i, r, w)
            f.release()
            submit()
        return failed


def make_backend(name: str = "local", workers: int | None = None, scheduler: str | None = None):
    if name == "local":
        return LocalPool(workers)
    if name == "dask":
        return DaskBackend(scheduler, workers)
    raise ValueError(f"unknown backend {name!r} (local, dask)")
