"""Design studies: many runs of one system over a grid, a sampled design, a Monte
Carlo or an optimisation, on a Dask cluster, into one Parquet table.

    import cosim
    res = cosim.study("examples/studies/road_classes.toml")   # -> StudyResults
    res.table                                                  # pyarrow.Table

The study file (:mod:`.spec`), its cases (:mod:`.design`, :mod:`.optimize`), the
client's checks (:mod:`.prepare`), the cluster and the table (:mod:`.engine`,
:mod:`.table`), the workers (:mod:`.worker`), the figure (:mod:`.plot`).
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from ..errors import UsageError
from .engine import StudyResults
from .spec import Study, from_dict, read

__all__ = ["Study", "StudyResults", "read", "run_study", "task_pool"]


def default_out(study: Study) -> Path:
    return Path("out") / "studies" / f"{study.name}.parquet"


def run_study(study, out=None, *, scheduler=None, workers=None, traces=False, fresh=False,
              retry_failed=False, progress=False, plot=None, dashboard=":8787",
              log=None) -> StudyResults:
    """Run a study; see :func:`cosim.study`."""
    from ..errors import StudyError, check_writable
    from . import engine, prepare

    if isinstance(study, (str, Path)):
        study = read(study)
    elif isinstance(study, dict):
        study = from_dict(study)
    elif not isinstance(study, Study):
        raise UsageError(f"study: expected the path of a study file, a dict or a Study, "
                         f"not {type(study).__name__}")
    out = Path(out) if out is not None else default_out(study)
    if out.suffix.lower() != ".parquet":
        raise StudyError(f"--out {out}: expected a .parquet file")
    check_writable(out)
    if plot is not None:
        check_writable(plot)
    if workers is not None and scheduler is not None:
        raise UsageError("study: give workers (a local cluster) or scheduler, not both")
    prepared = prepare.prepare(study)
    result = engine.run(prepared, out, scheduler=scheduler, workers=workers, traces=traces,
                        fresh=fresh, retry_failed=retry_failed, progress=progress,
                        dashboard=dashboard, log=log)
    if plot is not None:
        from .plot import plot as draw

        draw(result.table, prepared.info, plot, study.plot)
    return result


@contextmanager
def task_pool(workers=None, scheduler=None, timeout=None, dashboard=None):
    """A :class:`~cosim.studies.engine.TaskPool` on a local cluster of ``workers``
    processes (or the one at ``scheduler``), for runs that are not one system's cases
    (the paper's report): ``pool.submit(key, fn, *args)``, then ``pool.collect()``
    until ``len(pool)`` is 0; closed (its tasks cancelled) on leaving the block."""
    from uuid import uuid4

    from .engine import TaskPool, connect

    with connect(scheduler, workers, dashboard) as client:
        pool = TaskPool(client, f"cosim-task-{uuid4().hex[:8]}", timeout)
        try:
            yield pool
        finally:
            pool.close()
