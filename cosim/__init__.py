"""An fmpy-based co-simulation master for FMI 2.0 co-simulation FMUs described by SSP 1.0."""
__version__ = "0.1.0"

from .errors import CosimError  # noqa: E402

#: what ``cosim.X`` gives, imported when first used (``import cosim.cli`` stays light:
#: the command line takes over SIGINT and SIGTERM before the heavy imports)
_LAZY = {"System": "system", "CosimWarning": "api", "Results": "api", "load": "api",
         "save": "api", "simulate": "api"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")



def study(study, out=None, *, scheduler=None, workers=None, traces=False, fresh=False,
          retry_failed=False, progress=False, plot=None, dashboard=":8787", log=None):
    """Run a design study (many runs of one system) on a Dask cluster.

    Parameters
    ----------
    study : str or Path or dict
        A study file (TOML, :mod:`cosim.studies.spec`), or its keys as a dict (paths
        relative to the working directory).
    out : str or Path, optional
        The results table (Parquet), default ``out/studies/<name>.parquet``. Cases
        already in it (done or failed) are skipped: a study resumes.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler; default: a local cluster of
        ``workers`` processes (one thread each; default min(2, cores)).
    traces : bool
        Keep each case's time series (``<out stem>_traces/case_NNNNNN.parquet``).
    fresh, retry_failed : bool
        Start the table over; run the failed cases again.
    progress : bool
        A progress bar on stderr.
    plot : str or Path, optional
        A PNG of the results (the study's ``plot`` function, else a generic one).
    log : callable, optional
        ``log(str)`` for the lines of the run (the dashboard's address).

    Returns
    -------
    cosim.studies.StudyResults
        ``.table`` (pyarrow.Table, one row per case), ``.path``, and the counts.
    """
    from .studies import run_study  # Dask and pyarrow only when a study runs

    return run_study(study, out, scheduler=scheduler, workers=workers, traces=traces,
                     fresh=fresh, retry_failed=retry_failed, progress=progress, plot=plot,
                     dashboard=dashboard, log=log)


__all__ = ["CosimError", "CosimWarning", "Results", "System", "load", "save", "simulate", "study", "__version__"]
