"""cosim/cache.py: bounded, safe extraction of archives; the cache kept within its size.

Hostile archives are made here with zipfile: a symbolic link, an absolute path, an entry
that climbs out, one that expands past $COSIM_MAX_EXTRACT (declared, or only once
unpacked), and a disk that fills up (RLIMIT_FSIZE in the child). Each is refused in one
line naming the archive, and nothing it began to write stays behind. Also the XML the
master parses (an SSD, an FMU's modelDescription.xml): no external entity is read, no
entity expansion is let run away.
"""
from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from cosim import cache
from cosim.errors import CosimError
from tests import faulty
from tests.fresh import ROOT

PASSIVE = (ROOT / "examples" / "quarter_car_passive.ssd").read_text()


def ssp(path: Path, *extra, ssd=PASSIVE) -> Path:
    """An .ssp at ``path``: a SystemStructure.ssd and the ``extra`` (ZipInfo or name,
    data) entries."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        for info, data in extra:
            zf.writestr(info, data)
    return path


def link(name, target):
    info = zipfile.ZipInfo(name)
    info.external_attr = 0o120777 << 16   # S_IFLNK
    return info, target


def check(archive, env=None):
    """``cosim check ARCHIVE`` in a child: (exit status, stderr)."""
    proc = subprocess.run([sys.executable, "-m", "cosim", "check", str(archive)],
                          capture_output=True, text=True, env=faulty.env(**(env or {})),
                          cwd=ROOT, timeout=120)
    return proc.returncode, proc.stderr


def left_in(cache_dir: Path) -> list[str]:
    kind = cache_dir / "ssp"
    return sorted(p.name for p in kind.iterdir()) if kind.is_dir() else []


@pytest.mark.parametrize("entry, why", [
    (link("resources/link", "/etc/passwd"), "entry 'resources/link' is a symbolic link"),
    (("/tmp/outside.txt", "x"), "entry '/tmp/outside.txt' is an absolute path"),
    (("resources/../../outside.txt", "x"),
     "entry 'resources/../../outside.txt' climbs out of the archive"),
])
def test_a_link_an_absolute_or_a_climbing_entry_is_refused_in_one_line(tmp_path, entry, why):
    archive = ssp(tmp_path / "hostile.ssp", entry)
    code, err = check(archive, {"COSIM_CACHE": str(tmp_path / "cache"),
                                "TMPDIR": str(tmp_path)})
    assert code == 2 and "Traceback" not in err
    assert err.strip().splitlines() == [f"cosim: error: {archive}: {why}: refused"]
    assert left_in(tmp_path / "cache") == []
    assert not Path("/tmp/outside.txt").exists() and not (tmp_path / "outside.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "hostile.ssp"]


def test_an_archive_declaring_more_than_the_limit_is_refused(tmp_path):
    archive = ssp(tmp_path / "big.ssp", ("resources/big.bin", b"\0" * (3 << 20)))
    env = {"COSIM_CACHE": str(tmp_path / "cache"), "COSIM_MAX_EXTRACT": "2M"}
    code, err = check(archive, env)
    assert code == 2 and err.strip().splitlines() == [
        f"cosim: error: {archive}: expands to 3 MiB, more than the limit of 2 MiB "
        "($COSIM_MAX_EXTRACT): refused"]
    assert left_in(tmp_path / "cache") == []
    env["COSIM_MAX_EXTRACT"] = "4M"  # under the limit: extracted (and the check goes on)
    code, err = check(archive, env)
    assert "expands to" not in err and len(left_in(tmp_path / "cache")) == 1


def test_an_archive_that_holds_more_than_it_declares_is_refused(tmp_path):
    """An entry whose central directory says 10 bytes but whose data inflate to 3 MiB
    (a zip bomb's lie): refused, nothing kept."""
    archive = ssp(tmp_path / "liar.ssp", ("resources/big.bin", b"\0" * (3 << 20)))
    data = bytearray(archive.read_bytes())
    with zipfile.ZipFile(archive) as zf:
        info = zf.getinfo("resources/big.bin")
    real = (3 << 20).to_bytes(4, "little")
    for at in [i for i in range(len(data) - 3) if data[i:i + 4] == real]:
        data[at:at + 4] = (10).to_bytes(4, "little")  # local header and central directory
    archive.write_bytes(bytes(data))
    assert info.file_size == 3 << 20
    with pytest.raises(CosimError, match=r"liar.ssp: (not a zip archive|expands to more)"):
        cache.extract(archive, tmp_path / "out", most=1 << 20)
    code, err = check(archive, {"COSIM_CACHE": str(tmp_path / "cache"),
                                "COSIM_MAX_EXTRACT": "1M"})
    assert code == 2 and len(err.strip().splitlines()) == 1 and "liar.ssp: " in err
    assert left_in(tmp_path / "cache") == []


def _small_files():
    """In the child: no file may grow past 1 MiB (a full disk, as the writes see it)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # EFBIG instead of death
    resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))


def test_a_disk_that_fills_up_during_extraction_leaves_nothing(tmp_path):
    archive = ssp(tmp_path / "fat.ssp", ("resources/fat.bin", os.urandom(3 << 20)))
    proc = subprocess.run([sys.executable, "-m", "cosim", "check", str(archive)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env=faulty.env(COSIM_CACHE=str(tmp_path / "cache")),
                          preexec_fn=_small_files)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"cosim: error: {archive}: cannot extract into ")
    assert lines[0].endswith(": File too large")
    assert left_in(tmp_path / "cache") == []


def test_the_cache_evicts_the_least_recently_used_over_its_size(tmp_path, monkeypatch):
    import cosim

    monkeypatch.setenv("COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("COSIM_CACHE_MAX", "2M")
    archives = [ssp(tmp_path / f"s{i}.ssp", ("resources/pad.bin", os.urandom(900 << 10)))
                for i in range(3)]
    cosim.load(archives[0])
    time.sleep(0.05)
    cosim.load(archives[1])
    time.sleep(0.05)
    cosim.load(archives[0])            # used again: now the most recent
    time.sleep(0.05)
    assert len(left_in(tmp_path / "cache")) == 2
    cosim.load(archives[2])            # 2.7 MB > 2 MiB: the least recently used goes
    kept = left_in(tmp_path / "cache")
    assert len(kept) == 2 and any(k.startswith("s0-") for k in kept)
    assert any(k.startswith("s2-") for k in kept) and not any(k.startswith("s1-") for k in kept)


def test_a_bad_size_limit_is_one_line_naming_the_variable(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_MAX_EXTRACT", "lots")
    with pytest.raises(CosimError, match=r"^\$COSIM_MAX_EXTRACT='lots': expected a size"):
        cache.extract(ssp(tmp_path / "s.ssp"), tmp_path / "out")


def test_an_fmu_with_a_climbing_entry_is_refused_before_it_runs(tmp_path):
    built = faulty.fmus(tmp_path / "fmus")
    fmu = built["Faulty"]
    with zipfile.ZipFile(fmu, "a") as zf:
        zf.writestr("resources/../../../escaped.txt", "x")
    ssd = faulty.system(tmp_path / "s.ssd", built)
    (tmp_path / "tmp").mkdir()
    proc = faulty.cosim_run(ssd, env_extra={"TMPDIR": str(tmp_path / "tmp"),
                                            "COSIM_CACHE": str(tmp_path / "cache")})
    code, _, err = faulty.finished(proc)
    assert code == 2 and err.strip().splitlines()[-1] == (
        f"cosim: error: {fmu}: entry 'resources/../../../escaped.txt' climbs out of the "
        "archive: refused")
    assert list((tmp_path / "tmp").iterdir()) == [] and not (tmp_path.parent / "escaped.txt").exists()


# -- the XML the master parses ----------------------------------------------------------

SECRET = "do-not-read-this"


def _xxe(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text(SECRET)
    return f'<!DOCTYPE x [ <!ENTITY xxe SYSTEM "{secret.as_uri()}"> ]>'


def _bomb():
    ents = ['<!ENTITY a0 "lol">'] + [f'<!ENTITY a{i} "{f"&a{i - 1};" * 10}">' for i in range(1, 10)]
    return f"<!DOCTYPE x [ {' '.join(ents)} ]>"


@pytest.mark.parametrize("dtype, name, why", [
    ("xxe", "&xxe;", "Entity 'xxe' not defined"),
    ("bomb", "&a9;", "entity amplification"),
])
def test_an_ssd_reads_no_external_entity_and_expands_no_bomb(tmp_path, dtype, name, why):
    import cosim

    doctype = _xxe(tmp_path) if dtype == "xxe" else _bomb()
    text = PASSIVE.replace("?>", "?>\n" + doctype, 1).replace('name="quarter_car_passive"',
                                                              f'name="{name}"', 1)
    path = tmp_path / "hostile.ssd"
    path.write_text(text)
    with pytest.raises(CosimError) as info:
        cosim.load(path)
    assert str(info.value).startswith(f"{path}:") and why in str(info.value)
    assert SECRET not in str(info.value)


def test_a_model_description_reads_no_external_entity(tmp_path):
    from cosim import modeldesc

    built = faulty.fmus(tmp_path / "fmus")
    fmu = built["Block"]
    with zipfile.ZipFile(fmu) as zf:
        entries = {i.filename: zf.read(i) for i in zf.infolist()}
    md = entries["modelDescription.xml"].decode()
    md = md.replace("?>", "?>\n" + _xxe(tmp_path), 1).replace('modelName="Block"',
                                                             'modelName="&xxe;"', 1)
    entries["modelDescription.xml"] = md.encode()
    hostile = tmp_path / "Hostile.fmu"
    with zipfile.ZipFile(hostile, "w") as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    try:
        read = modeldesc.read(hostile)
    except CosimError as exc:
        assert SECRET not in str(exc)
    else:
        assert SECRET not in repr(vars(read))
