"""Run a study's cases on a Dask cluster and keep every finished case in its table.

A local cluster by default (``workers`` processes of one thread each), or an
existing one by its scheduler's address. The client submits one task per case
(:func:`cosim.studies.worker.run_case`) to a worker with a free thread
(:class:`CasePool`), collects them as they finish, writes their rows
(:class:`~cosim.studies.table.ResultsTable`) and keeps the progress bar. It watches
each running case's time (the task reports its start, a Dask event): a case past the
study's ``timeout`` is cancelled, its worker restarted, and the case recorded failed.
A worker that dies (an FMU's crash) is replaced by its nanny and its case goes to
another; a case that has taken two workers with it is recorded failed.
"""
from __future__ import annotations

import logging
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
    cores, at most 2)."""
    import os

    from distributed import LocalCluster

    n = workers or max(1, min(2, os.cpu_count() or 1))
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                        dashboard_address=dashboard, silence_logs=logging.ERROR)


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


class CasePool:
    """Hand cases to workers, one per worker thread, and collect their rows.

    The client places each case on a worker of its choice (``workers=[address]``),
    never a second one on a worker busy with one: a worker process that dies (an
    FMU's crash, a kill) takes only the case it was running, which the pool gives to
    another worker, once; a case whose second worker dies too is recorded failed. A
    case running longer than ``timeout`` is cancelled, its worker restarted (its
    thread cannot be stopped, its process can), and the case recorded failed.
    """

    ATTEMPTS = 2

    def __init__(self, client, plugin_name: str, key_prefix: str, timeout: float | None):
        self.client, self.plugin_name, self.prefix = client, plugin_name, key_prefix
        self.timeout = timeout
        self.queue = []      # (case, params) waiting for a worker
        self.futures = {}    # future -> case
        self.where = {}      # case -> worker address
        self.params = {}     # case -> params
        self.attempts = {}   # case -> workers tried
        self.started = {}    # case -> monotonic start on its current worker
        self.slots = {}      # worker address -> threads
        self.redone = 0
        client.subscribe_topic(TOPIC, self._on_start)

    def _on_start(self, event):
        _, msg = event
        self.started[int(msg["case"])] = time.monotonic()

    @property
    def running(self) -> int:
        return sum(1 for c in self.futures.values() if c in self.started)

    def __len__(self) -> int:
        return len(self.futures) + len(self.queue)

    def submit(self, case: int, params: dict) -> None:
        self.params[case] = params
        self.queue.append(case)

    def collect(self, wait: float = POLL) -> list[dict]:
        """Rows of the cases that finished within ``wait`` seconds, failed, or timed out."""
        from distributed import wait as dwait

        rows = self._check_workers()
        self._dispatch()
        if self.futures:
            try:
                finished = dwait(list(self.futures), timeout=wait,
                                 return_when="FIRST_COMPLETED").done
            except TimeoutError:
                finished = ()
            for fut in finished:
                if fut in self.futures:
                    row = self._row(fut, self._forget(fut))
                    if row is not None:
                        rows.append(row)
        elif self.queue:
            time.sleep(wait)  # no worker yet: wait for one
        return rows + self._timed_out()

    def _forget(self, fut) -> int:
        case = self.futures.pop(fut)
        self.where.pop(case, None)
        self.started.pop(case, None)
        return case

    def _dispatch(self) -> None:
        busy = {}
        for case in self.futures.values():
            busy[self.where[case]] = busy.get(self.where[case], 0) + 1
        free = [w for w, n in self.slots.items() for _ in range(n - busy.get(w, 0))]
        while self.queue and free:
            case, worker = self.queue.pop(0), free.pop(0)
            attempt = self.attempts.get(case, 0) + 1
            self.attempts[case] = attempt
            fut = self.client.submit(run_case, self.plugin_name, case, self.params[case],
                                     key=f"{self.prefix}-{case}-{attempt}", pure=False,
                                     workers=[worker], allow_other_workers=False)
            self.futures[fut] = case
            self.where[case] = worker

    def _check_workers(self) -> list[dict]:
        """Follow the workers that came and went; a case on a gone one is given to
        another worker, or recorded failed if it was its second."""
        self.slots = dict(self.client.nthreads())
        rows = []
        for fut, case in list(self.futures.items()):
            worker = self.where[case]
            if worker in self.slots:
                continue
            self._forget(fut)
            fut.cancel()
            if self.attempts[case] < self.ATTEMPTS:
                self.queue.insert(0, case)
                self.redone += 1
            else:
                rows.append(self._failed(case, worker, "the worker process died running "
                                         f"this case, {self.attempts[case]} times (an FMU "
                                         "crashed?)"))
        return rows

    def _failed(self, case, worker, error, wall=None) -> dict:
        return {"case": case, "status": "failed", "error": error, "wall_s": wall,
                "worker": worker, "_params": self.params.pop(case)}

    def _row(self, fut, case) -> dict | None:
        if fut.status == "finished":
            try:
                row = fut.result()
            except Exception:  # noqa: BLE001 - its worker went away before we got it
                self.attempts[case] -= 1  # not the case's fault: run it again
                self.queue.insert(0, case)
                self.redone += 1
                fut.release()
                return None
            row["_params"] = self.params.pop(case)
        else:
            exc = fut.exception()
            row = self._failed(case, None, f"{type(exc).__name__}: {' '.join(str(exc).split())}")
        fut.release()
        return row

    def _timed_out(self) -> list[dict]:
        if self.timeout is None:
            return []
        now, rows = time.monotonic(), []
        for fut, case in list(self.futures.items()):
            t0 = self.started.get(case)
            if t0 is None or now - t0 < self.timeout:
                continue
            worker = self.where[case]
            self._forget(fut)
            fut.cancel()
            try:  # the case's thread cannot be stopped: its process can
                self.client.restart_workers([worker], raise_for_error=False)
            except Exception as exc:  # noqa: BLE001 - a worker without a nanny, say
                logging.getLogger("cosim.study").warning("could not restart %s: %s", worker, exc)
            self.slots.pop(worker, None)
            rows.append(self._failed(case, worker, f"timed out after {self.timeout:g} s "
                                     "(worker restarted)", now - t0))
        return rows

    def close(self) -> None:
        self.client.unsubscribe_topic(TOPIC)

    def cancel_all(self) -> None:
        for fut in self.futures:
            fut.cancel()
        self.futures.clear()
        self.queue.clear()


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
            pool = CasePool(client, plugin.name, f"cosim-case-{digest[:10]}", study.timeout)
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
            except BaseException:
                pool.cancel_all()
                raise
            finally:
                counts["redone"] = pool.redone
                bar.close()
                pool.close()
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
