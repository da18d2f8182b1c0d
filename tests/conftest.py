"""Test-session hooks.

``PNEUSIM_STRICT=1`` (set by ``.ci/run``) turns every skipped test into a failure, so
that CI cannot pass by skipping what it was meant to run (a missing libcosimpy, gcc or
libtbb12, FMUs not built). An expected failure (``xfail``) is left as it is. Skips
raised while a module is collected (a module-level ``pytest.importorskip``) fail the
collection the same way.
"""
import os

import pytest

STRICT = os.environ.get("PNEUSIM_STRICT") == "1"


def _why(longrepr):
    # a skip's longrepr is (file, line, "Skipped: reason")
    return longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if STRICT and rep.skipped and not hasattr(rep, "wasxfail"):
        rep.outcome = "failed"
        rep.longrepr = f"skipped, which PNEUSIM_STRICT=1 makes a failure: {_why(rep.longrepr)}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    rep = outcome.get_result()
    if STRICT and rep.skipped:
        rep.outcome = "failed"
        rep.longrepr = (f"{collector.nodeid}: skipped while collected, which "
                        f"PNEUSIM_STRICT=1 makes a failure: {_why(rep.longrepr)}")


@pytest.fixture(scope="module")
def client():
    """A local Dask cluster of two worker processes and a client of it (the studies'
    tests), one per test module."""
    from distributed import Client

    from cosim.studies.engine import local_cluster

    cluster = local_cluster(2, dashboard=":0")
    with Client(cluster) as c:
        yield c
    cluster.close()
