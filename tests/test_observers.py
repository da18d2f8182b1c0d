"""cosim/observers.py: one writer per result, a sidecar valid on every path, rows whole,
samples streamed to the CSV without a copy in memory."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from cosim.errors import OutputError
from cosim.observers import CsvRecorder, write_json
from tests import faulty
from tests.fresh import ROOT


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return faulty.fmus(tmp_path_factory.mktemp("fmus"))


def test_a_second_run_into_the_same_csv_is_refused_naming_the_holders_pid(built, tmp_path):
    ssd = faulty.system(tmp_path / "slow.ssd", built, stop=1.0, step_sleep=0.003)
    first = faulty.cosim_run(ssd, "--out", "r.csv", cwd=tmp_path)
    try:
        assert faulty.wait_for(lambda: (tmp_path / "r.json").is_file()
                               and faulty.sidecar(tmp_path / "r.csv")["status"] == "running")
        second = faulty.cosim_run(ssd, "--out", "r.csv", cwd=tmp_path)
        code, _, err = faulty.finished(second)
        assert code == 2 and "Traceback" not in err
        assert err.strip().splitlines()[-1] == (
            f"cosim: error: cannot write r.csv: another run (pid {first.pid}) is writing it")
    finally:
        code, _, err = faulty.finished(first)
    assert code == 0, err
    rows = faulty.rows(tmp_path / "r.csv")  # the first run's rows alone, in order
    t = np.array([r[0] for r in rows])
    np.testing.assert_allclose(t, np.arange(1001) * 1e-3, atol=1e-12)
    assert faulty.sidecar(tmp_path / "r.csv")["status"] == "completed"


def test_in_one_process_a_claimed_csv_is_refused_too(tmp_path):
    first, second = CsvRecorder(tmp_path / "r.csv"), CsvRecorder(tmp_path / "r.csv")
    first.claim()
    try:
        with pytest.raises(OutputError, match=rf"another run \(pid {os.getpid()}\) is writing it"):
            second.claim()
    finally:
        first.release()
    second.claim()  # free again
    second.release()


def test_a_run_that_cannot_start_leaves_no_csv_and_an_old_one_as_it_was(built, tmp_path):
    import cosim
    from cosim.errors import CosimError

    s = cosim.System("broken", stop_time=0.01, step=1e-3)
    s.add_component("trouble", str(tmp_path / "missing.fmu"))
    with pytest.raises(CosimError):
        cosim.simulate(s, out=tmp_path / "new.csv")
    assert not (tmp_path / "new.csv").exists() and not (tmp_path / "new.json").exists()
    (tmp_path / "old.csv").write_text("time,x\n0.0,1.0\n")
    with pytest.raises(CosimError):
        cosim.simulate(s, out=tmp_path / "old.csv")
    assert (tmp_path / "old.csv").read_text() == "time,x\n0.0,1.0\n"


def test_the_sidecar_is_strict_json_non_finite_numbers_null(tmp_path):
    path = tmp_path / "r.json"
    write_json(path, {"a": float("nan"), "b": [float("inf"), -np.inf, np.float64(2.5)],
                      "c": {"d": np.int32(3), "e": np.array([1.0, np.nan])}, "f": tmp_path})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [None, None, 2.5], "c": {"d": 3, "e": [1.0, None]},
                                "f": str(tmp_path)}


def test_a_sidecar_that_cannot_be_written_whole_leaves_the_old_one(tmp_path, monkeypatch):
    from cosim import observers

    path = tmp_path / "r.json"
    write_json(path, {"status": "running"})

    def full(src, dst):  # the new sidecar did not make it (a full disk, say)
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(observers.os, "replace", full)
    with pytest.raises(OutputError, match="No space left on device"):
        write_json(path, {"status": "completed"})
    monkeypatch.undo()
    assert json.loads(path.read_text()) == {"status": "running"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]  # no temporary file


def test_a_write_a_signal_cuts_short_is_completed_no_row_half_written(tmp_path, monkeypatch):
    from cosim import observers

    rec = CsvRecorder(tmp_path / "r.csv")
    rec.start(["a", "b"], {}, {})
    real, cut = os.write, [True]

    def interrupted_write(fd, data):
        if cut[0] and len(data) > 40:  # half a block goes out, then Ctrl-C
            cut[0] = False
            real(fd, bytes(data[:len(data) // 2 + 3]))
            raise KeyboardInterrupt
        return real(fd, data)
    monkeypatch.setattr(observers.os, "write", interrupted_write)
    t = np.arange(1, 11) * 0.1
    with pytest.raises(KeyboardInterrupt):
        rec.observe_block(t, np.stack([t, 2 * t], axis=1))
    rec.finish(KeyboardInterrupt())
    rows = faulty.rows(tmp_path / "r.csv")
    assert [r[0] for r in rows] == t.tolist() and [r[2] for r in rows] == (2 * t).tolist()
    side = faulty.sidecar(tmp_path / "r.csv")
    assert (side["status"], side["signal"], side["rows"], side["last_time"]) == (
        "interrupted", "SIGINT", 10, 1.0)


def test_with_out_no_copy_in_memory_and_the_results_read_back_to_the_bit(built, tmp_path,
                                                                           monkeypatch):
    import cosim
    from cosim import api

    ssd = faulty.system(tmp_path / "s.ssd", built, stop=0.3)
    held = cosim.simulate(ssd)

    class NoMemory:
        def __init__(self, *args, **kwargs):
            raise AssertionError("a MemoryRecorder with out=")
    monkeypatch.setattr(api, "MemoryRecorder", NoMemory)
    streamed = cosim.simulate(ssd, out=tmp_path / "s.csv")
    assert (streamed.samples, streamed.last_time) == (301, 0.3)
    assert streamed.columns == held.columns
    for name in held.columns:  # read back from the CSV: the same numbers, bit for bit
        assert np.array_equal(streamed[name], held[name]), name
    np.testing.assert_allclose(held["trouble.y"], held["time"], atol=1e-15)
    monkeypatch.undo()
    kept = cosim.simulate(ssd, out=tmp_path / "k.csv", memory=True)
    assert kept.data is not None and np.array_equal(kept["trouble.y"], held["trouble.y"])


def test_a_read_only_file_system_is_named_as_such(built, tmp_path):
    if shutil.which("unshare") is None:
        raise AssertionError("this test needs util-linux's unshare (a read-only mount)")
    ssd = faulty.system(tmp_path / "s.ssd", built, stop=0.01)
    ro = tmp_path / "ro"
    ro.mkdir()
    run = (f"mount -t tmpfs -o ro,size=64k none {ro} && exec {sys.executable} -m cosim run "
           f"{ssd} --out {ro}/r.csv")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", run], capture_output=True, text=True,
                          env=faulty.env(), cwd=ROOT, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        f"cosim: error: cannot write {ro}/r.csv: {ro}: Read-only file system")


def test_a_disk_that_fills_up_during_the_run_ends_the_csv_at_a_whole_row(built, tmp_path):
    """A real full disk (a 64 KiB tmpfs in a mount namespace): the run ends in one line
    naming the file and ENOSPC, exit 2; the CSV ends at the last whole row, and the
    sidecar (the space the cut block held given back) says failed and counts them."""
    if shutil.which("unshare") is None:
        raise AssertionError("this test needs util-linux's unshare (a small mount)")
    ssd = faulty.system(tmp_path / "s.ssd", built, stop=10.0)
    small = tmp_path / "small"
    small.mkdir()
    run = (f"mount -t tmpfs -o size=64k none {small} && {sys.executable} -m cosim run "
           f"{ssd} --out {small}/r.csv; echo \"exit $?\"; cat {small}/r.csv > {tmp_path}/r.csv;"
           f" cat {small}/r.json > {tmp_path}/r.json")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", run], capture_output=True, text=True,
                          env=faulty.env(), cwd=ROOT, timeout=120)
    assert proc.stdout.strip() == "exit 2", proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        f"cosim: error: cannot write {small}/r.csv: No space left on device"), proc.stderr
    rows = faulty.rows(tmp_path / "r.csv")  # every one whole
    t = np.array([r[0] for r in rows])
    assert 100 < len(rows) < 10001
    np.testing.assert_allclose(t, np.arange(len(rows)) * 1e-3, atol=1e-12)
    side = faulty.sidecar(tmp_path / "r.csv")
    assert (side["status"], side["rows"], side["last_time"]) == ("failed", len(rows), t[-1])
    assert side["error"].endswith("No space left on device")
