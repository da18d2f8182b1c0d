"""cosim/messages.py and the logger of cosim/native.c: FMU messages as the FMU meant them.

A message is a printf format and its arguments (FMI 2.0 §2.1.5): formatted in C, cut at
4 KiB with its length noted, repeats counted, the last 20 per component in the sidecar;
the kit's skeleton (examples/thirdparty/fmi2_cs.h) and the Faulty FMU log through it,
in the master's process and in a child's alike. PythonFMU passes its messages as the
format: a '%' in one is text, not a conversion.
"""
from __future__ import annotations

import pytest

from cosim.messages import MESSAGE_MAX, MessageLog, cut
from tests import faulty
from tests.fresh import ROOT, run_fresh

FLOOD = 16 << 20  # the Faulty's one message: "state dump: " and 16 MiB of "x"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return faulty.fmus(tmp_path_factory.mktemp("fmus"))


def test_a_long_message_is_cut_at_4_kib_with_its_length():
    text = cut("x" * 10_000)
    assert len(text.encode()) < MESSAGE_MAX and text.endswith(" … [cut: 10000 bytes]")
    assert cut("short") == "short"
    # cut before (by the C logger at 4095 bytes), its full length passed along
    assert cut("y" * 4095, 123_456).endswith("[cut: 123456 bytes]")


def test_repeats_are_counted_and_the_last_twenty_kept():
    log = MessageLog()
    for k in range(30):
        log.add("car", 1, "logStatusWarning", f"step {k}")
        for _ in range(3):
            log.add("car", 1, "logStatusWarning", "tolerance not met")
    records = log.records("car")
    assert len(records) == 20
    assert records[-1] == (1, "logStatusWarning", "tolerance not met", 3)
    assert records[-2] == (1, "logStatusWarning", "step 29", 1)
    log.add("car", 0, "logAll", "fine")
    assert log.last("car") == "tolerance not met" and log.last("car", 0) == "fine"
    summary = log.summary()["car"][-1]
    assert summary == {"status": "ok", "category": "logAll", "text": "fine", "count": 1}


@pytest.mark.parametrize("isolate", [None, "trouble"])
def test_a_flood_is_cut_and_chatter_counted_in_the_sidecar(built, tmp_path, isolate):
    import cosim

    flood = faulty.system(tmp_path / "flood.ssd", built, stop=0.01, fault=6)
    cosim.simulate(flood, out=tmp_path / "flood.csv", isolate=isolate)
    kept = faulty.sidecar(tmp_path / "flood.csv")["messages"]["trouble"]
    assert len(kept) == 1 and kept[0]["count"] == 10   # once per step, counted
    text = kept[0]["text"]
    assert text.startswith("state dump: xxxx") and len(text.encode()) < MESSAGE_MAX
    assert text.endswith(f" … [cut: {len('state dump: ') + FLOOD} bytes]")
    chatter = faulty.system(tmp_path / "chatter.ssd", built, stop=1.0, fault=7)
    cosim.simulate(chatter, out=tmp_path / "chatter.csv", isolate=isolate)
    kept = faulty.sidecar(tmp_path / "chatter.csv")["messages"]["trouble"]
    assert len(kept) == 20
    assert [(m["text"], m["count"]) for m in kept[-3:]] == [
        ("solver tolerance not met", 100), ("900 steps, t = 0.900 s", 1),
        ("solver tolerance not met", 99)]
    assert {m["status"] for m in kept} == {"warning"}


def test_the_skeleton_s_own_errors_read_formatted(built, tmp_path):
    """fmi2_cs.h logs "%s: value reference %u out of range" with its arguments."""
    import fmpy

    from cosim import modeldesc
    from cosim.errors import SimulationError
    from cosim.slave import FmpySlave

    fmu = built["Block"]
    slave = FmpySlave("block", modeldesc.read(fmu), fmpy.extract(str(fmu), tmp_path / "x"))
    slave.instantiate()
    try:
        with pytest.raises(SimulationError) as info:
            slave.set(slave.batch("Real", [99]))
    finally:
        slave.free()
    assert str(info.value) == ("component 'block': fmi2SetReal returned error: "
                               "fmi2SetReal: value reference 99 out of range")
    assert "%" not in str(info.value)


def test_a_percent_in_a_pythonfmu_message_is_text_not_a_conversion(tmp_path):
    """Our Table unit names a missing file in its error: a name with %s and %n in it
    reads as it is (formatted, it would read arguments that are not there)."""
    message = run_fresh("tests.messages_tasks:table_error", str(ROOT / "build" / "fmus"),
                        "no%s%such%n%d.csv", str(tmp_path))
    assert "file 'no%s%such%n%d.csv' not found" in message
