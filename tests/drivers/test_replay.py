"""The replay backend: a card recording fed to a model computes what the cards made it compute."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.writer import Writer

from drivers import wire
from drivers.base import BadBlock, CardSpec, DacBlock
from drivers.loopback import LoopbackDriver
from drivers.replay import METADATA_NAME, RecordingCards, ReplayCards, ReplayEnded
from models import write_models as wm
from rts.daq.reader import read
from rts.model import load
from rts.runner import Runner
from tests.drivers.zenoh_helpers import REPO, endpoint, free_port
from tests.rts.daemon_proc import env, status

MODEL = REPO / "models" / "gemini_p1_et.yaml"
WORLD = REPO / "models" / "gemini_world.yaml"
START = 1_400_000_000 * 2048


class _Keep:
    """A runner sink that keeps every block."""

    def __init__(self):
        self.blocks = []

    def write_block(self, cycle, gps_ns, data):
        self.blocks.append((cycle, data.copy()))


def _noisy_loopback(model, seed):
    """Cards whose ADC carries noise plus the DAC looped back: the model's outputs feed its inputs."""
    adc = [CardSpec("adc", c.card, c.model, c.channels, c.bits, model.card_rate) for c in model.adc]
    dac = [CardSpec("dac", c.card, c.model, c.channels, c.bits, model.card_rate) for c in model.dac]
    rng = np.random.default_rng(seed)

    def source(cycle, n):
        return [rng.normal(0, 300, (n, s.channels)).astype(np.int32) for s in adc]

    loop = {(0, k): (0, k) for k in range(dac[0].channels)}
    return LoopbackDriver(adc, dac, model.block * model.oversample, start_cycle=START, source=source,
                          loop=loop)


def _run(driver, blocks=None):
    """P1's model with its safe settings against ``driver``: every block of its DAQ list."""
    r = Runner(MODEL, driver, clock="free")
    for name, value in wm.safe_settings("gemini_p1_et").items():
        r.put(name, value)
    keep = _Keep()
    r.add_daq_sink(keep)
    with r:
        if blocks is None:
            with pytest.raises(ReplayEnded):
                r.run()
        else:
            r.run(blocks=blocks)
    return keep.blocks


def test_a_replayed_recording_computes_what_the_cards_made_the_model_compute(tmp_path):
    path = tmp_path / "p1_cards.mcap"
    cards = RecordingCards(_noisy_loopback(load(MODEL), seed=3), path, "X1", "P1", block=2)
    live = _run(cards, blocks=600)
    assert cards.sets == 600
    replay = ReplayCards(path)
    assert (replay.sets, replay.host, replay.rate, replay.block) == (600, "P1", 2048, 2)
    again = _run(replay)
    assert replay.dac_written == 600 and replay.dac_refused == 0
    assert [c for c, _ in again] == [c for c, _ in live]
    a = np.concatenate([d for _, d in live], axis=1)
    b = np.concatenate([d for _, d in again], axis=1)
    assert np.count_nonzero(a) > 0.5 * a.size     # the blends and loops carry the noise
    np.testing.assert_array_equal(b, a)           # though nothing the replay's DAC writes comes back


def test_replay_keeps_the_cards_and_refuses_a_dac_block_for_another_cycle(tmp_path):
    path = tmp_path / "cards.mcap"
    spec = CardSpec("adc", 0, "PCIe-16AI64SSC", 4, 16, 2048, 2)
    dspec = CardSpec("dac", 0, "PCIe-16AO16", 3, 20, 2048)
    rec = RecordingCards(LoopbackDriver([spec], [dspec], 2, start_cycle=100,
                                        source=lambda c, n: [np.full((n, 4), c, np.int32)]),
                         path, "X1", "P9", block=2)
    assert rec.configure() == ([spec], [dspec])
    for _ in range(3):
        blocks = rec.read_adc(0.1)
        rec.write_dac([DacBlock(0, blocks[0].cycle, blocks[0].gps_ns, np.zeros((2, 3), np.int32))])
    rec.close()
    rep = ReplayCards(path)
    assert rep.configure() == ([spec], [dspec])
    first = rep.read_adc(0.1)
    assert first[0].cycle == 100 and first[0].gps_ns == wire.cycle_to_gps_ns(100, 2048)
    np.testing.assert_array_equal(first[0].counts, np.full((2, 4), 100))
    with pytest.raises(BadBlock, match="cycle 104, expected 100"):
        rep.write_dac([DacBlock(0, 104, 0, np.zeros((2, 3), np.int32))])
    assert [rep.read_adc(0.1)[0].cycle for _ in range(2)] == [102, 104]
    with pytest.raises(ReplayEnded, match="all 3 ADC sets replayed"):
        rep.read_adc(0.1)


class _Delivering(LoopbackDriver):
    """Loopback cards that hand their sets over (as ``ZenohCards.deliver_to``), on ``push``."""

    def deliver_to(self, on_set=None, on_lost=None):
        self.on_set = on_set

    def push(self):
        return self.on_set(LoopbackDriver.read_adc(self, 0.1))


def test_a_delivered_set_the_model_did_not_run_is_not_recorded(tmp_path):
    # a daemon stopping (or halted) drops the sets still coming: the replay must not run them
    spec = CardSpec("adc", 0, "PCIe-16AI64SSC", 4, 16, 2048, 2)
    cards = _Delivering([spec], [], 2, start_cycle=100, source=lambda c, n: [np.full((n, 4), c, np.int32)])
    rec = RecordingCards(cards, tmp_path / "cards.mcap", "X1", "P9", block=2)
    rec.configure()
    ran = iter([True, False, True])
    rec.deliver_to(lambda blocks: next(ran))
    assert [cards.push() for _ in range(3)] == [True, False, True]
    rec.close()
    rep = ReplayCards(tmp_path / "cards.mcap")
    assert rep.sets == rec.sets == 2
    assert [rep.read_adc(0.1)[0].cycle for _ in range(2)] == [100, 104]


def _recording_by_hand(path, frames):
    info = wire.card_set_info("P9", 2048, 2, "lockstep", [{"index": 0, "model": "PCIe-16AI64SSC",
                                                          "channels": 4, "bits": 16, "rate": 2048}], [])
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata(METADATA_NAME, {"ifo": "X1", "info": json.dumps(info)})
        ch = w.register_channel(topic="rts/X1/cards/P9/adc/0", message_encoding="gemini-rts.block", schema_id=0)
        for k, fr in enumerate(frames):
            w.add_message(ch, log_time=k, publish_time=k, data=fr)
        w.finish()


def test_a_malformed_recording_is_refused_naming_the_file_and_the_message(tmp_path):
    good = wire.encode_block(wire.ADC, 0, 2048, 0, 0, np.zeros((2, 4), np.int32))
    bad = tmp_path / "bad.mcap"
    _recording_by_hand(bad, [good, good[:-3]])
    with pytest.raises(ValueError, match=r"bad\.mcap: message 1 \(rts/X1/cards/P9/adc/0\): block of 69 bytes, but its header announces 2 samples"):
        ReplayCards(bad)
    other = tmp_path / "daq.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(ValueError, match=r"daq\.mcap: not a card recording"):
        ReplayCards(other)


@pytest.mark.slow
def test_rts_run_replays_what_it_recorded_against_rts_sim(tmp_path):
    # the daemon against the world over Zenoh, recording its ADC sets and its DAQ list;
    # then the same model file against the recording: the same DAQ, sample for sample
    port = free_port()
    sim = subprocess.Popen(
        [sys.executable, "-m", "rts.cli", "sim", str(WORLD), "--clock", "lockstep", "--block", "2",
         "--seed", "4", "--platforms", "P1", "--listen", endpoint(port)], cwd=REPO, env=env(), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    run = [sys.executable, "-m", "rts.cli", "run", str(MODEL), "--no-restore", "--autosave", "0"]
    daemon_port = free_port()
    try:
        live = subprocess.Popen(
            run + ["--card-host", "P1", "--connect", endpoint(port), "--listen", endpoint(daemon_port),
                   "--settings", str(tmp_path / "live.snap"), "--record", str(tmp_path / "live.mcap"),
                   "--record-adc", str(tmp_path / "cards.mcap")],
            cwd=REPO, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # run until some seconds of blocks are in, then stop it as an operator would
        cycle = lambda: status(daemon_port, model="x1isip1", running=True)["cycle"] or 0  # noqa: E731
        give_up = time.monotonic() + 120
        while not cycle() and time.monotonic() < give_up:
            time.sleep(0.5)
        deadline = cycle() + 3 * 2048
        while cycle() < deadline:
            assert time.monotonic() < give_up, "the lockstep run did not advance 3 s in 2 min"
            time.sleep(0.5)
        live.send_signal(signal.SIGTERM)
        _, err = live.communicate(timeout=60)
        assert live.returncode == 0, err
    finally:
        sim.send_signal(signal.SIGTERM)
        sim.communicate(timeout=60)
    again = subprocess.run(
        run + ["--replay", str(tmp_path / "cards.mcap"), "--listen", endpoint(free_port()),
               "--settings", str(tmp_path / "again.snap"), "--record", str(tmp_path / "again.mcap")],
        cwd=REPO, env=env(), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert "ADC sets replayed" in again.stderr
    replay = ReplayCards(tmp_path / "cards.mcap")
    assert replay.sets >= 3 * 1024
    for name in ("X1:ISI-P1_BLND_X_DQ", "X1:ISI-P1_CART2ACT_1_DQ"):
        t0, x0 = read(tmp_path / "live.mcap", name)
        t1, x1 = read(tmp_path / "again.mcap", name)
        assert len(x1) == len(x0) and np.any(x0 != 0), name
        np.testing.assert_array_equal(t1, t0)
        np.testing.assert_array_equal(x1, x0, err_msg=name)
