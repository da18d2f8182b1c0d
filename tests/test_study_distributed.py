"""A study on a cluster of separate processes: ``dask scheduler`` and two ``dask
worker`` processes on loopback, each worker in a directory and FMU cache of its own
(the FMUs reach them from the client, in the study's worker plugin).

The results equal the local cluster's bit for bit; a worker killed in the middle of a
case has that case redone by the other, and the table is complete.
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import cosim
import cosim.studies
from tests.fresh import ROOT

PASSIVE = ROOT / "examples" / "quarter_car_passive.ssd"
DASK = Path(sys.executable).parent / "dask"
STUDY = {"name": "d", "system": str(PASSIVE), "stop": 0.4,
         "params": {"road.t0": 0.05, "road.amplitude": 0.02},
         "grid": {"car.Ms": [2000.0, 2600.0]},
         "sample": {"method": "sobol", "n": 4, "seed": 1,
                    "params": {"car.bs": {"low": 2e3, "high": 8e3, "log": True}}},
         "kpis": {"a_w": {"function": "models.metrics:kpi_weighted_rms",
                          "args": {"column": "car.a_s"}},
                  "dtl": "models.metrics:kpi_dynamic_tyre_load"}}


def _start(args, cwd, env=None):
    return subprocess.Popen([str(DASK), *args], cwd=cwd, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    from distributed import Client

    top = tmp_path_factory.mktemp("dask")
    sfile = top / "scheduler.json"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(sfile)], top)]
    try:
        deadline = time.monotonic() + 120
        while not sfile.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sfile.read_text())["address"]
        for i in range(2):
            home = top / f"worker{i}"
            home.mkdir()
            env = {**os.environ, "COSIM_CACHE": str(home / "cache"), "OPENBLAS_NUM_THREADS": "1"}
            procs.append(_start(["worker", address, "--nthreads", "1", "--nworkers", "1",
                                 "--no-dashboard", "--local-directory", str(home)], home, env))
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=180)
            yield address, client
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "d.parquet"
    return cosim.study(STUDY, out, workers=2, dashboard=":0").table


def _values(table):
    return table.drop_columns(["wall_s", "worker"])


def test_a_cluster_of_processes_gives_the_local_results_bit_for_bit(cluster, local, tmp_path):
    address, _ = cluster
    res = cosim.study(STUDY, tmp_path / "d.parquet", scheduler=address, traces=True)
    assert res.done == 8 and res.failed == 0
    assert _values(res.table).drop_columns(["traces"]).equals(
        _values(local).drop_columns(["traces"]))
    workers = {r["worker"] for r in res.table.to_pylist()}
    assert len(workers) == 2  # both took cases
    run = json.loads(pq.read_schema(tmp_path / res.table.column("traces")[0].as_py())
                     .metadata[b"pneusim.run"])
    cache = run["fmus"]["car"]["path"]
    assert "/worker0/cache/" in cache or "/worker1/cache/" in cache  # sent, not shared


def test_a_worker_killed_mid_case_has_its_case_redone_and_the_table_is_complete(
        cluster, local, tmp_path):
    address, client = cluster
    # the same cases, each holding its worker half a second longer (a KPI shipped
    # beside the study file), so that the kill finds a case running
    (tmp_path / "slowkpis.py").write_text(
        "import time\nfrom models.metrics import kpi_weighted_rms\n"
        "def a_w(run, **kw):\n    time.sleep(0.5)\n    return kpi_weighted_rms(run, **kw)\n")
    study = json.loads(json.dumps(STUDY))
    study["kpis"]["a_w"]["function"] = "slowkpis:a_w"
    spec = cosim.studies.from_dict(study, source="slow", base=tmp_path)
    out = tmp_path / "k.parquet"
    result = {}
    thread = threading.Thread(target=lambda: result.update(
        res=cosim.study(spec, out, scheduler=address)))
    thread.start()
    victim = None
    deadline = time.monotonic() + 180
    while victim is None and time.monotonic() < deadline:
        journal = out.with_name(out.name + ".journal")
        rows = journal.read_text().count("\n") - 1 if journal.exists() else 0
        busy = [w for w, keys in client.processing().items() if keys]
        if rows >= 1 and len(busy) == 2:
            victim = busy[0]
        time.sleep(0.05)
    assert victim is not None
    pid = client.run(os.getpid, workers=[victim])[victim]
    os.killpg(os.getpgid(pid), signal.SIGKILL)  # the worker and its nanny
    thread.join(300)
    res = result["res"]
    assert res.redone >= 1 and res.failed == 0
    table = pq.read_table(out)
    assert table.num_rows == 8 and set(table.column("status").to_pylist()) == {"done"}
    assert _values(table).drop_columns(["traces"]).equals(_values(local).drop_columns(["traces"]))
    after = [r for r in table.to_pylist() if r["worker"] == victim]
    assert len(after) < 8
