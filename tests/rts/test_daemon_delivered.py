"""The daemon on the ADC clock over Zenoh, in process: blocks run on the thread that
assembled their ADC set, and an unexpected error there stops the daemon and is raised."""

import threading

import pytest

from drivers.zsession import make_config
from rts.daemon import Daemon
from sim_hw.card_server import CardServer
from tests.drivers.standin_world import LoopbackWorld
from tests.drivers.zenoh_helpers import free_port, listen_session, server_thread
from tests.rts.conftest import DATA


@pytest.fixture
def card_host():
    port = free_port()
    with listen_session(port) as s, CardServer(LoopbackWorld(rate=2048), s, "X1", block=4,
                                               clock="lockstep", platforms=["P1"],
                                               start_cycle=0) as server:
        with server_thread(server):
            yield port


def _daemon(port, tmp_path):
    cfg = make_config(connect=[f"tcp/127.0.0.1:{port}"], listen=[f"tcp/127.0.0.1:{free_port()}"])
    d = Daemon(DATA / "ch_cards.yaml", cfg, cards="zenoh", card_host="P1",
               settings_file=tmp_path / "x1crd.snap", autosave=0)
    d.configure()
    d.activate()
    return d


def _run_in_thread(d):
    out = {}

    def target():
        try:
            d.run()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    return t, out


def test_blocks_run_off_the_daemon_thread_and_it_stops_cleanly(card_host, tmp_path):
    d = _daemon(card_host, tmp_path)
    try:
        ran_on = set()
        step = d.runner.step

        def spy(*args, **kwargs):
            ran_on.add(threading.get_ident())
            return step(*args, **kwargs)

        d.runner.step = spy
        t, out = _run_in_thread(d)
        with d.source.lock:
            while d.runner.diag.blocks < 200:
                assert d.source.block_done.wait(10), "no blocks"
        d.stop()
        t.join(10)
        assert not t.is_alive() and "error" not in out
        assert ran_on and t.ident not in ran_on and d.state == "active"
    finally:
        d.shutdown()


def test_an_unexpected_error_in_a_block_stops_the_daemon_and_is_raised(card_host, tmp_path):
    d = _daemon(card_host, tmp_path)
    try:
        def broken(*args, **kwargs):
            raise RuntimeError("the kernel broke")

        d.runner.step = broken
        t, out = _run_in_thread(d)
        t.join(30)
        assert not t.is_alive()
        assert isinstance(out.get("error"), RuntimeError) and "kernel broke" in str(out["error"])
    finally:
        d.shutdown()
