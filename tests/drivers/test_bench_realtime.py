"""bench/realtime.py runs: the world and both platform daemons as real processes, briefly.

No figure is asserted (speed is the bench's business): only that the three
processes ran, were measured, and report what an open-loop GEMINI start
must show (every DACKILL still tripped, STATE_WORD's DACKILL bit set), and
that the bare-Zenoh floor of the same shape ran before them. Under ordinary
scheduling: real-time daemons on a loaded CI machine would starve pytest.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.drivers.zenoh_helpers import REPO

DACKILL_BIT = 0x80


@pytest.mark.slow
def test_realtime_bench_measures_three_daemons(tmp_path):
    out = subprocess.run(
        [sys.executable, str(REPO / "bench" / "realtime.py"), "--seconds", "3", "--settings",
         "2048x2", "--floor-seconds", "1", "--open-loop", "--no-record", "--keep", str(tmp_path),
         "--rt-priority", "0", "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout)
    (r,) = result["settings"]
    assert "error" not in r, r["error"]
    assert (r["rate"], r["block"], r["loops_closed"], r["rt_priority"]) == (2048, 2, False, 0)
    assert r["blocks"] > 0 and r["period_us"] == pytest.approx(2 / 2048 * 1e6)
    assert set(r["daemons"]) == {"x1isip1", "x1isip2"}
    for d in r["daemons"].values():
        assert not d["watchdog_ok"] and d["state_word"] & DACKILL_BIT
        assert d["blocks"] == r["blocks"] and 0 <= d["answers_late"] <= r["blocks"]
        assert 0 <= d["overruns"] and d["cpu_meter_max_us"] > 0
    assert r["world"]["blocks_whole_run"] >= r["blocks"]
    assert (tmp_path / "2048x2" / "timing.npz").is_file()
    floor = r["floor"]      # the bare-Zenoh chain of the same shape, measured first
    assert (floor["rate"], floor["block"]) == (2048, 2) and floor["blocks"] == 1024
    assert 0 <= floor["answered_in_time_fraction"] <= 1
    assert set(floor["cpu_percent"]) == {"pacer", "P1", "P2"}
