"""Run a study's cases on a Dask cluster and keep every finished case in its table.

A local cluster by default (``workers`` processes of one thread each), or an
existing one by its scheduler's address. The client submits one task per case
(:func:`cosim.studies.worker.run_case`) to a worker with a free thread
(:class:`TaskPool`), collects them as they finish, writes their rows
(:class:`~cosim.studies.table.ResultsTable`) and keeps the progress bar. It watches
each running case's time (the task reports its start, a Dask event): a case past the
study's ``timeout`` is cancelled, its worker restarted, and the case recorded failed.
A worker that dies (an FMU's crash) is replaced by its nanny and its case goes to
another; a case that has taken two workers with it is recorded failed.
"""
from __future__ import annotations

import logging
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ..errors import StudyError
from .progress import Progress
from .table import ResultsTable
from .worker import TOPIC, StudyPlugin, run_case

#: how often the client looks at the running cases (timeouts, the progress bar), s
POLL = 0.25
#: how often it asks the scheduler which workers there are, s
WORKERS_EVERY = 1.0


@dataclass
class StudyResults:
    """What :func:`cosim.study` returns: the table and what this run did."""

    path: Path
    table: object  # pyarrow.Table, every case run so far
    done: int      # cases that finished in this run, as done
    failed: int    # ... as failed
    skipped: int   # cases already in the table
    redone: int    # cases given to another worker after theirs died
    wall_s: float
    dashboard: str | None

    def __repr__(self) -> str:
        return (f"StudyResults({str(self.path)!r}: {self.table.num_rows} cases; this run "
                f"{self.done} done, {self.failed} failed, {self.skipped} skipped, "
                f"{self.redone} redone, "
                f"{self.wall_s:.1f} s)")


def local_cluster(workers: int | None = None, dashboard: str | None = ":8787"):
    """A local cluster of ``workers`` processes of one thread each (default: the
    cores, at most 2), without Dask's statistical profiler in the workers.

    The profiler samples every thread of a worker each 10 ms, holding the GIL that a
    case's Python (the PythonFMU units) needs: with it, a 200-case study on 2 workers
    took 26.7 s against 25.8 s (docs/performance.md). Set in the configuration that the
    nannies give every worker process they start, also one they start again."""
    import copy
    import os

    import dask
    from distributed import LocalCluster

    n = workers or max(1, min(2, os.cpu_count() or 1))
    # a nanny merges its config into Dask's at the top level only: a whole copy of
    # the "distributed" section, so that the setting is its own and outlives this call
    section = copy.deepcopy(dask.config.get("distributed"))
    section["worker"]["profile"]["enabled"] = False
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                        dashboard_address=dashboard, silence_logs=logging.ERROR,
                        config={"distributed": section})


@contextmanager
def connect(scheduler, workers: int | None, dashboard: str | None):
    """A Dask client: ``scheduler`` itself if it is one (a ``distributed.Client``, left
    open), of the cluster at the address ``scheduler``, else of a new
    :func:`local_cluster`."""
    from distributed import Client

    if isinstance(scheduler, Client):
        yield scheduler
        return
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="15s")
        except (OSError, TimeoutError) as exc:
            raise StudyError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = local_cluster(workers, dashboard)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


@dataclass
class Outcome:
    """How a task ended: ``ok`` with its ``value``, or not with an ``error`` (one line)."""

    key: object
    ok: bool
    value: object = None
    error: str | None = None
    worker: str | None = None
    wall_s: float | None = None


class TaskPool:
    """Hand tasks to workers, one per worker thread, and collect them as they end.

    The client places each task on a worker of its choice (``workers=[address]``),
    never a second one on a worker busy with one: a worker process that dies (an
    FMU's crash, a kill) takes only the task it was running, which the pool gives to
    another worker, once; a task whose second worker dies too has failed. A task
    running longer than ``timeout`` is cancelled, its worker restarted (its thread
    cannot be stopped, its process can), and it has failed. ``fn(*args)`` runs in
    the worker (:func:`~cosim.studies.worker.run_task`); its exception is its error.
    """

    ATTEMPTS = 2

    def __init__(self, client, key_prefix: str, timeout: float | None = None):
        self.client, self.prefix, self.timeout = client, key_prefix, timeout
        self.queue = []      # keys waiting for a worker
        self.tasks = {}      # key -> (fn, args)
        self.futures = {}    # future -> key
        self.where = {}      # key -> worker address
        self.attempts = {}   # key -> workers tried
        self.sent = {}       # key -> times handed to a worker
        self.started = {}    # key -> monotonic start on its current worker
        self.slots = {}      # worker address -> threads
        self._seen = -math.inf  # when the workers were last asked for
        self.redone = 0
        self._topic = f"{TOPIC}-{key_prefix}"
        client.subscribe_topic(self._topic, self._on_start)

    def _on_start(self, event):
        _, msg = event
        self.started[msg["key"]] = time.monotonic()

    @property
    def running(self) -> int:
        return sum(1 for k in self.futures.values() if k in self.started)

    def __len__(self) -> int:
        return len(self.futures) + len(self.queue)

    def submit(self, key, fn, *args) -> None:
        """Run ``fn(*args)`` on a worker; ``key`` (an int or str) names it."""
        self.tasks[key] = (fn, args)
        self.queue.append(key)

    def collect(self, wait: float = POLL) -> list[Outcome]:
        """The tasks that ended within ``wait`` seconds, failed, or timed out."""
        from distributed import wait as dwait

        ended = self._check_workers()
        self._dispatch()
        if self.futures:
            try:
                finished = dwait(list(self.futures), timeout=wait,
                                 return_when="FIRST_COMPLETED").done
            except TimeoutError:
                finished = ()
            for fut in finished:
                if fut in self.futures:
                    out = self._outcome(fut)
                    if out is not None:
                        ended.append(out)
        elif self.queue:
            time.sleep(wait)  # no worker yet: wait for one
        return ended + self._timed_out()

    def _forget(self, fut):
        key = self.futures.pop(fut)
        return key, self.where.pop(key, None), self.started.pop(key, None)

    def _dispatch(self) -> None:
        from .worker import run_task

        busy = {}
        for key in self.futures.values():
            busy[self.where[key]] = busy.get(self.where[key], 0) + 1
        free = [w for w, n in self.slots.items() for _ in range(n - busy.get(w, 0))]
        while self.queue and free:
            key, worker = self.queue.pop(0), free.pop(0)
            attempt = self.attempts.get(key, 0) + 1
            self.attempts[key] = attempt
            self.sent[key] = self.sent.get(key, 0) + 1
            fn, args = self.tasks[key]
            fut = self.client.submit(run_task, self._topic, key, fn, *args,
                                     key=f"{self.prefix}-{key}-{self.sent[key]}", pure=False,
                                     workers=[worker], allow_other_workers=False)
            self.futures[fut] = key
            self.where[key] = worker

    def _again(self, key) -> None:
        self.queue.insert(0, key)
        self.redone += 1

    def _failed(self, key, worker, error, wall=None) -> Outcome:
        del self.tasks[key]
        return Outcome(key, False, error=error, worker=worker, wall_s=wall)

    def _check_workers(self) -> list[Outcome]:
        """Follow the workers that came and went; a task on a gone one is given to
        another worker, or has failed if it was its second (asked at most every
        :data:`WORKERS_EVERY` s: a round trip to the scheduler)."""
        now = time.monotonic()
        if now - self._seen < WORKERS_EVERY and self.slots:
            return []
        self._seen = now
        self.slots = dict(self.client.nthreads())
        ended = []
        for fut, key in list(self.futures.items()):
            if self.where[key] in self.slots:
                continue
            _, worker, t0 = self._forget(fut)
            fut.cancel()
            if t0 is None and self.sent[key] <= 3 * self.ATTEMPTS:
                self.attempts[key] -= 1  # it had not started there: no attempt of its own
                self.queue.insert(0, key)
            elif self.attempts[key] < self.ATTEMPTS:
                self._again(key)
            else:
                ended.append(self._failed(key, worker, "the worker process died running "
                                          f"it, {self.attempts[key]} times (an FMU crashed?)"))
        return ended

    def _outcome(self, fut) -> Outcome | None:
        key, worker, t0 = self._forget(fut)
        wall = None if t0 is None else time.monotonic() - t0
        try:
            if fut.status == "finished":
                try:
                    value = fut.result()
                except Exception:  # noqa: BLE001 - its worker went away before we got it
                    self.attempts[key] -= 1  # not the task's fault: run it again
                    self._again(key)
                    return None
                del self.tasks[key]
                return Outcome(key, True, value, worker=worker, wall_s=wall)
            exc = fut.exception()
            return self._failed(key, worker, f"{type(exc).__name__}: "
                                f"{' '.join(str(exc).split())}", wall)
        finally:
            fut.release()

    def _timed_out(self) -> list[Outcome]:
        if self.timeout is None:
            return []
        now, ended = time.monotonic(), []
        for fut, key in list(self.futures.items()):
            t0 = self.started.get(key)
            if t0 is None or now - t0 < self.timeout:
                continue
            _, worker, _ = self._forget(fut)
            fut.cancel()
            try:  # the task's thread cannot be stopped: its process can
                self.client.restart_workers([worker], raise_for_error=False)
            except Exception as exc:  # noqa: BLE001 - a worker without a nanny, say
                logging.getLogger("cosim.study").warning("could not restart %s: %s", worker, exc)
            self.slots.pop(worker, None)
            ended.append(self._failed(key, worker, f"timed out after {self.timeout:g} s "
                                      "(worker restarted)", now - t0))
        return ended

    def close(self) -> None:
        for fut in self.futures:
            fut.cancel()
        self.futures.clear()
        self.queue.clear()
        self.client.unsubscribe_topic(self._topic)


class CasePool:
    """The study's cases on a :class:`TaskPool`: ``submit(case, params)``, and rows."""

    def __init__(self, pool: TaskPool, plugin_name: str):
        self.pool, self.plugin_name = pool, plugin_name
        self.params = {}

    @property
    def running(self) -> int:
        return self.pool.running

    def __len__(self) -> int:
        return len(self.pool)

    def submit(self, case: int, params: dict) -> None:
        self.params[case] = params
        self.pool.submit(case, run_case, self.plugin_name, case, params)

    def collect(self) -> list[dict]:
        rows = []
        for out in self.pool.collect():
            if out.ok:
                row = out.value
            else:
                row = {"case": out.key, "status": "failed", "error": out.error,
                       "wall_s": out.wall_s}
            row["worker"] = out.worker
            row["_params"] = self.params.pop(out.key)
            rows.append(row)
        return rows


def run(prepared, out, *, scheduler=None, workers=None, traces=False, fresh=False,
        retry_failed=False, progress=False, dashboard=":8787", log=None) -> StudyResults:
    """Run the cases of ``prepared`` not yet in the table ``out``."""
    study = prepared.study
    log = log or (lambda s: None)
    t_start = time.perf_counter()
    table = ResultsTable(out, prepared.info, prepared.types, list(study.kpis))
    rows = table.open(fresh=fresh)
    keep = {"done"} if retry_failed else {"done", "failed"}
    finished = {c for c, r in rows.items() if r["status"] in keep}
    settings = {"params": prepared.typed(study.params), "stop": prepared.stop, "step": prepared.step, "algorithm": study.algorithm,
                "record": study.record, "kpis": study.kpis, "traces": traces}
    digest = prepared.info["study_sha256"]
    plugin = StudyPlugin(f"cosim-study-{digest[:12]}", prepared.archive, prepared.modules,
                         settings)
    counts = {"done": 0, "failed": 0, "redone": 0}
    total = len(prepared.cases) if study.optimize is None else study.optimize.trials
    dash = None
    try:
        with connect(scheduler, workers, dashboard) as client:
            dash = client.dashboard_link
            log(f"{study.name}: {total} cases, {len(finished)} in {out} already; "
                f"Dask dashboard: {dash}")
            client.register_plugin(plugin)
            tasks = TaskPool(client, f"cosim-case-{digest[:10]}", study.timeout)
            pool = CasePool(tasks, plugin.name)
            bar = Progress(total, len(finished), enabled=progress)

            def keep_row(row):
                params = row.pop("_params")
                data = row.pop("_traces", None)
                row.update({f"param.{n}": v for n, v in params.items()})
                if data is not None:
                    row["traces"] = table.write_traces(row["case"], *data)
                table.add(row)
                counts[row["status"]] += 1
                bar.update(row["status"], pool.running)

            try:
                if study.optimize is None:
                    _run_cases(prepared, pool, finished, keep_row, bar)
                else:
                    from .optimize import run_trials

                    run_trials(prepared, pool, rows, finished, keep_row, bar,
                               sum(client.nthreads().values()))
            finally:
                counts["redone"] = tasks.redone
                bar.close()
                tasks.close()
                try:
                    client.unregister_worker_plugin(plugin.name)
                except Exception:  # noqa: BLE001,S110 - workers already gone
                    pass
    finally:
        table.close()
    return StudyResults(Path(out), table.arrow(), counts["done"], counts["failed"],
                        len(finished), counts["redone"], time.perf_counter() - t_start, dash)


def _run_cases(prepared, pool, finished, keep_row, bar) -> None:
    for case, params in enumerate(prepared.cases):
        if case not in finished:
            pool.submit(case, params)
    while len(pool):
        for row in pool.collect():
            keep_row(row)
        bar.update(None, pool.running)
