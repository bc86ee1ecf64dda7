"""``rts run``: the daemon's lifecycle, clean shutdown, restored settings, bad input, ADC loss."""

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import zenoh

from drivers import wire
from drivers.zsession import make_config
from rts import snap
from rts.daq import DaqFile
from tests.rts.daemon_proc import DATA, REPO, ch, ch_json, daemon, env, free_port, status

@pytest.mark.slow
def test_sigterm_finishes_the_recording_saves_settings_and_the_next_start_restores_them(tmp_path):
    settings = tmp_path / "safe.snap"
    rec = tmp_path / "rec.mcap"
    with daemon(tmp_path, "--cards", "loopback", "--clock", "timer", "--record", str(rec),
                settings=settings) as (port, proc):
        st = status(port)
        assert st["state"] == "active" and st["recording"] == str(rec) and st["restored"] == 0
        assert st["daq_dropped"] == 0
        ch(port, "put", "FILT_GAIN", "3.25")
        ch(port, "put", "FILT_OFFSET", "2")
        ch(port, "sw", "FILT", "OFFSET", "ON")
        ch(port, "put", "LEVEL", "7")
        time.sleep(2.5)
    assert proc.returncode == 0
    err = proc.stderr.read()
    assert "recording" in err and "closed" in err and f"settings saved to {settings}" in err

    saved = snap.read(settings).values
    assert saved["X1:TST-FILT_GAIN"] == 3.25 and saved["X1:TST-LEVEL"] == 7.0
    assert saved["X1:TST-FILT_SW1S"] & 0x8  # OFFSET requested
    assert not any(k.endswith(("_SW1", "_SW2", "_RSET")) for k in saved)  # momentary: not saved

    d = DaqFile(rec)
    assert d.complete  # summary and index written at shutdown
    t, x = d.read("X1:TST-FILT_OUT_DQ")
    assert np.allclose(np.diff(t), 1 / 1024) and t[-1] - t[0] > 2.0
    assert np.allclose(x[-1024:], 3.25 * 2, rtol=1e-9)  # OUT = GAIN x OFFSET, 1024 Hz

    with daemon(tmp_path, "--cards", "loopback", "--clock", "timer", settings=settings) as (port, _):
        assert status(port)["restored"] == len(snap.read(settings).loadable())
        v = ch_json(port, "get", "FILT_GAIN", "LEVEL", "FILT_SWSTAT")
        assert v["X1:TST-FILT_GAIN"] == 3.25 and v["X1:TST-LEVEL"] == 7.0
        assert v["X1:TST-FILT_SWSTAT"] & (1 << 11)  # OFFSET on again
    with daemon(tmp_path, "--cards", "loopback", "--clock", "free", "--no-restore",
                settings=settings) as (port, _):
        assert ch_json(port, "get", "FILT_GAIN") == {"X1:TST-FILT_GAIN": 1.0}


def _ask(session, key, payload: bytes):
    replies = list(session.get(key, payload=payload, timeout=3.0))
    assert replies, f"no reply on {key}"
    r = replies[0]
    if r.ok is not None:
        return True, wire.decode_json(r.ok.payload.to_bytes())
    return False, wire.decode_json(r.err.payload.to_bytes())


def test_bad_requests_are_refused_with_reasons_and_the_daemon_keeps_serving(tmp_path):
    with daemon(tmp_path, "--cards", "loopback", "--clock", "timer") as (port, proc):
        key = lambda leaf: wire.model_key("X1", "x1tst", leaf)  # noqa: E731
        with zenoh.open(make_config(connect=[f"tcp/127.0.0.1:{port}"])) as s:
            status(port)
            cases = [
                ("ch/put", b"\xff\x00not json", "JSON"),
                ("ch/put", wire.encode_json({"name": 5}), "needs 'name'"),
                ("ch/get", b'{"v": "9.0", "names": []}', "rts-wire 9.0"),
                ("awg", b"[]", ""),
                ("awg", wire.encode_json({"op": "start", "channel": "X1:TST-FILT_EXC",
                                          "waveform": "chirp"}), "waveform 'chirp' unknown"),
                ("awg", wire.encode_json({"op": "start", "channel": "X1:TST-FILT_EXC",
                                          "waveform": "arb", "file": "/etc/passwd"}),
                 "excitation parameter 'file' unknown"),
                ("awg", wire.encode_json({"op": "start", "channel": "X1:TST-NOPE_EXC",
                                          "waveform": "sine"}), "no filter module"),
                ("awg", wire.encode_json({"op": "start", "channel": "X1:TST-FILT_EXC",
                                          "waveform": "sine", "duration": -1}),
                 "duration must be positive"),
                ("awg", wire.encode_json({"op": "reboot"}), "expected 'start', 'stop' or 'list'"),
            ]
            for leaf, payload, reason in cases:
                ok, body = _ask(s, key(leaf), payload)
                assert not ok and reason in body["error"], (leaf, payload, body)
            ok, body = _ask(s, key("ch/put"), wire.encode_json({"name": "X1:TST-FILT_GAIN",
                                                                "value": 2}))
            assert ok and body == {"v": wire.VERSION_STR, "name": "X1:TST-FILT_GAIN",
                                   "old": 1.0, "value": 2.0}
            ok, body = _ask(s, key("awg"), wire.encode_json({"op": "list"}))
            assert ok and body["excitations"] == []
        assert status(port)["state"] == "active" and proc.poll() is None


def test_a_bad_model_file_is_one_line_naming_file_and_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((DATA / "ch_cards.yaml").read_text().replace("rate: 2048", "rate: 3000"))
    r = subprocess.run([sys.executable, "-m", "rts.cli", "run", str(bad), "--cards", "loopback"],
                       cwd=REPO, env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.startswith("rts run: ") and f"{bad}:" in r.stderr and "3000" in r.stderr


def _cards(port):
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.drivers.serve_standin", "--listen", f"tcp/127.0.0.1:{port}",
         "--clock", "realtime", "--rate", "2048", "--block", "4", "--platforms", "P1"],
        cwd=REPO, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def _wait_state(port, state, model="x1crd", timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        st = status(port, model=model)
        if st["state"] == state:
            return st
        time.sleep(0.1)
    raise AssertionError(f"daemon still {st['state']!r} after {timeout} s, expected {state!r}")


def _wait_adc_bit_clear(port, timeout=10.0):
    """Until STATE_WORD's ADC bit reads clear: refreshed with the readbacks, and a loaded
    machine may stall the card process past 100 ms now and then, which rightly sets it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        word = ch_json(port, "--model", "x1crd", "get", "X1:FEC-91_STATE_WORD")["X1:FEC-91_STATE_WORD"]
        if not word & 0x4:
            return
        time.sleep(0.2)
    raise AssertionError(f"STATE_WORD {word:#x}: the ADC bit still set after {timeout} s of ADC blocks")


@pytest.mark.slow
def test_when_the_adc_stops_the_daemon_keeps_serving_and_recovers_on_its_own(tmp_path):
    cport = free_port()
    cards = _cards(cport)
    try:
        with daemon(tmp_path, "--cards", "zenoh", "--card-host", "P1", "--clock", "adc",
                    "--connect", f"tcp/127.0.0.1:{cport}", model=DATA / "ch_cards.yaml",
                    name="x1crd") as (port, proc):
            _wait_state(port, "active")
            _wait_adc_bit_clear(port)
            cards.send_signal(signal.SIGKILL)
            cards.wait(10)
            st = _wait_state(port, "error")
            v = ch_json(port, "get", "X1:FEC-91_STATE_WORD", "X1:CRD-LEVEL", "X1:FEC-91_FE_STATUS")
            assert v["X1:FEC-91_STATE_WORD"] & 0x4  # the ADC bit
            assert v["X1:CRD-LEVEL"] == 0.0  # channels still served
            cards = _cards(cport)
            st = _wait_state(port, "active")
            assert st["recoveries"] >= 1 and proc.poll() is None
            _wait_adc_bit_clear(port)
    finally:
        cards.kill()
        cards.wait(10)


@pytest.mark.slow
def test_a_killed_daemon_restarts_with_the_settings_it_autosaved(tmp_path):
    settings = tmp_path / "safe.snap"
    with daemon(tmp_path, "--cards", "loopback", "--clock", "timer", "--autosave", "0.5",
                settings=settings) as (port, proc):
        ch(port, "put", "FILT_GAIN", "-0.75")
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            if settings.exists() and snap.read(settings).values["X1:TST-FILT_GAIN"] == -0.75:
                break
            time.sleep(0.1)
        proc.kill()  # no chance to save at shutdown
        proc.wait(10)
    with daemon(tmp_path, "--cards", "loopback", "--clock", "timer", settings=settings) as (port, _):
        assert ch_json(port, "get", "FILT_GAIN") == {"X1:TST-FILT_GAIN": -0.75}


@pytest.mark.slow
def test_ipc_crosses_between_two_daemons(tmp_path):
    with daemon(tmp_path, "--cards", "loopback", "--clock", "timer", "--no-restore",
                model=DATA / "ch_ipc_rx.yaml", name="x1ipr",
                settings=tmp_path / "r.snap") as (rport, _):
        with daemon(tmp_path, "--cards", "loopback", "--clock", "timer", "--no-restore",
                    "--connect", f"tcp/127.0.0.1:{rport}", model=DATA / "ch_ipc_tx.yaml",
                    name="x1ipt", settings=tmp_path / "t.snap") as (tport, _):
            ch(tport, "put", "X1:IPT-LEVEL", "12.5", prefix=())
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                v = ch_json(rport, "get", "X1:IPR-RECV_MON")
                if v["X1:IPR-RECV_MON"] == 12.5:
                    break
                time.sleep(0.1)
            assert v["X1:IPR-RECV_MON"] == 12.5
