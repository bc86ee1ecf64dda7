"""The card link over real Zenoh sessions on loopback: lockstep, realtime, discovery."""

import numpy as np
import pytest

from drivers import wire
from drivers.base import DacBlock
from drivers.zenoh_cards import ZenohCards
from sim_hw.card_server import CardServer
from tests.drivers.standin_world import LoopbackWorld, expected_adc
from tests.drivers.zenoh_helpers import (adc_arrays, answer, assert_sets_equal, connect_session,
                                         free_port, listen_session, query_until, run_model,
                                         server_thread)

BLOCK = 4


@pytest.fixture
def sessions():
    port = free_port()
    with listen_session(port) as a, connect_session(port) as b:
        yield a, b


def test_configure_learns_the_cards(sessions):
    srv, cli = sessions
    world = LoopbackWorld(rate=4096)
    with CardServer(world, srv, "X1", block=BLOCK, clock="lockstep", platforms=["P1"]):
        drv = ZenohCards(cli, "X1", "P1")
        adc, dac = drv.configure()
        assert adc == world.cards("P1")[0] and dac == world.cards("P1")[1]
        assert (drv.rate, drv.block, drv.info["clock"]) == (4096, BLOCK, "lockstep")
        assert not drv.paced  # a lockstep host sets no wall-clock deadline for the runner


def test_lockstep_matches_the_world_stepped_in_process(sessions):
    """Lockstep over Zenoh gives bit for bit what stepping the world in one process gives."""
    srv, cli = sessions
    world = LoopbackWorld()
    n = 200
    with CardServer(world, srv, "X1", block=BLOCK, clock="lockstep", platforms=["P1"],
                    start_cycle=2048 * 1000) as server, ZenohCards(cli, "X1", "P1") as drv:
        drv.configure()
        drv.activate()
        with server_thread(server):
            seen = run_model(drv, n)
    want = expected_adc({}, answer, n, BLOCK, platforms=("P1",))
    assert_sets_equal(adc_arrays(seen), [w["P1"] for w in want])
    cycles = [s[0].cycle for s in seen]
    assert cycles == list(range(2048 * 1000, 2048 * 1000 + n * BLOCK, BLOCK))
    assert seen[0][0].gps_ns == 1000 * 10**9
    assert drv.stats.malformed == drv.stats.out_of_sequence == 0
    assert server.stats.dac_bad_stamp == server.stats.dac_malformed == 0


def test_lockstep_serves_two_platforms_in_one_world(sessions):
    srv, cli = sessions
    world = LoopbackWorld()
    n = 50
    with CardServer(world, srv, "X1", block=BLOCK, clock="lockstep") as server, \
            ZenohCards(cli, "X1", "P1") as d1, ZenohCards(cli, "X1", "P2") as d2:
        for d in (d1, d2):
            d.configure()
            d.activate()
        with server_thread(server):
            s1, s2 = [], []
            for _ in range(n):
                s1 += run_model(d1, 1)
                s2 += run_model(d2, 1)
    want = expected_adc({}, answer, n, BLOCK)
    assert_sets_equal(adc_arrays(s1), [w["P1"] for w in want])
    assert_sets_equal(adc_arrays(s2), [w["P2"] for w in want])


def test_realtime_applies_each_answer_in_the_next_block_or_holds(sessions):
    """Realtime: every ADC block shows the DAC answer to the previous one, or the last output
    sample held when the server counted that answer missing; the sequence is never broken."""
    srv, cli = sessions
    world = LoopbackWorld(rate=2048)
    n = 300
    with CardServer(world, srv, "X1", block=BLOCK, clock="realtime", platforms=["P1"],
                    start_cycle=0) as server, ZenohCards(cli, "X1", "P1") as drv:
        drv.configure()
        drv.activate()
        with server_thread(server) as result:
            seen = run_model(drv, n)
    stats = result["stats"]
    cycles = [s[0].cycle for s in seen]
    assert np.all(np.diff(cycles) == BLOCK)
    applied = world.applied["P1"]
    k0 = cycles[0] // BLOCK
    held = 0
    for k in range(1, n):
        answer_prev = answer(seen[k - 1])[0]
        got = applied[k0 + k]
        if np.array_equal(got, answer_prev):
            continue
        held += 1
        np.testing.assert_array_equal(got, np.repeat(applied[k0 + k - 1][-1:], BLOCK, axis=0))
    assert held <= stats.dac_missed
    assert stats.dac_applied + stats.dac_missed >= n - 1


def test_a_host_of_another_major_version_is_refused(sessions):
    srv, cli = sessions
    key = wire.card_key("X1", "P9", "info")
    q = srv.declare_queryable(key, lambda query: query.reply(query.key_expr, b'{"v":"2.1","rate":1}'))
    try:
        with pytest.raises(wire.ProtocolMismatch, match=r"rts-wire 2\.1.*rts-wire 1\.0"):
            ZenohCards(cli, "X1", "P9").configure()
    finally:
        q.undeclare()


def test_the_server_refuses_a_runner_of_another_major_version(sessions):
    srv, cli = sessions
    with CardServer(LoopbackWorld(), srv, "X1", block=BLOCK, platforms=["P1"]):
        replies = query_until(cli, wire.card_key("X1", "P1", "info"), b'{"v":"3.0"}')
    assert replies and replies[0].err is not None
    text = replies[0].err.payload.to_bytes().decode()
    assert "rts-wire 3.0" in text and "rts-wire 1.0" in text


def test_no_host_answers():
    port = free_port()
    with listen_session(port) as s:
        with pytest.raises(TimeoutError, match="no card host answered on rts/X1/cards/P1/info"):
            ZenohCards(s, "X1", "P1", info_timeout=0.2).configure()


def test_lockstep_serve_can_stop_and_resume_without_losing_a_block(sessions):
    """serve(blocks=n) twice, or a stop while a block waits for its answer: the sequence and
    the data are those of one uninterrupted run."""
    srv, cli = sessions
    world = LoopbackWorld()
    with CardServer(world, srv, "X1", block=BLOCK, platforms=["P1"], start_cycle=0) as server, \
            ZenohCards(cli, "X1", "P1") as drv:
        drv.configure()
        drv.activate()
        with server_thread(server, blocks=10):
            seen = run_model(drv, 10)
        with server_thread(server):  # stopped while block 20 waits for its answer
            seen += run_model(drv, 10)
            adc = drv.read_adc(2.0)
        with server_thread(server):
            drv.write_dac([DacBlock(0, adc[0].cycle, adc[0].gps_ns, answer(adc)[0])])
            seen += [adc] + run_model(drv, 9)
    want = expected_adc({}, answer, 30, BLOCK, platforms=("P1",))
    assert_sets_equal(adc_arrays(seen), [w["P1"] for w in want])


def test_realtime_timing_record_has_one_row_per_block(sessions, tmp_path):
    """The realtime per-block record: each published block's cycle, and for each DAC card the
    time its answer took, positive, present for every answer the server applied."""
    srv, cli = sessions
    world = LoopbackWorld(rate=2048)
    n = 200
    with CardServer(world, srv, "X1", block=BLOCK, clock="realtime", platforms=["P1"],
                    start_cycle=0) as server, ZenohCards(cli, "X1", "P1") as drv:
        drv.configure()
        drv.activate()
        with server_thread(server) as result:
            run_model(drv, n)
    stats = result["stats"]
    assert len(stats.cycles) == len(stats.lateness_s) == stats.blocks
    assert stats.cycles == list(range(0, stats.blocks * BLOCK, BLOCK))
    answers = np.asarray(stats.answer_s["P1/dac0"])
    assert answers.shape == (stats.blocks,)
    seen = answers[np.isfinite(answers)]
    assert seen.size >= stats.dac_applied > 0 and np.all(seen > 0)
    pc = stats.answer_percentiles()["P1/dac0"]
    assert pc["never"] == stats.blocks - seen.size
    assert pc["p50_us"] <= pc["p99_us"] <= pc["max_us"] == seen.max() * 1e6
    stats.save_timing(tmp_path / "t.npz")
    z = np.load(tmp_path / "t.npz")
    np.testing.assert_array_equal(z["cycle"], stats.cycles)
    np.testing.assert_array_equal(z["answer_s/P1/dac0"], answers)


def test_delivered_sets_run_on_the_callback_thread_and_match_lockstep_in_process(sessions):
    """deliver_to: each complete set is handed over on the thread that assembled it, the DAC
    block is written from there, and lockstep gives what stepping the world in process gives;
    without a handler, read_adc gets the sets again."""
    import threading

    srv, cli = sessions
    world = LoopbackWorld()
    n = 100
    seen, threads, done = [], set(), threading.Event()

    def on_set(adc):
        threads.add(threading.get_ident())
        seen.append(adc)
        counts = answer(adc)
        drv.write_dac([DacBlock(0, adc[0].cycle, adc[0].gps_ns, counts[0])])
        if len(seen) == n:
            drv.deliver_to(None)     # the next sets are queued for read_adc
            done.set()

    with CardServer(world, srv, "X1", block=BLOCK, clock="lockstep", platforms=["P1"],
                    start_cycle=0) as server, ZenohCards(cli, "X1", "P1") as drv:
        drv.configure()
        drv.deliver_to(on_set)
        drv.activate()
        with server_thread(server):
            assert done.wait(30), f"{len(seen)} of {n} sets delivered"
            more = run_model(drv, 3)
    want = expected_adc({}, answer, n + 3, BLOCK, platforms=("P1",))
    assert_sets_equal(adc_arrays(seen + more), [w["P1"] for w in want])
    assert threads and threading.get_ident() not in threads
    assert server.stats.dac_bad_stamp == server.stats.dac_malformed == 0


def test_resync_lets_the_next_set_start_a_new_sequence(sessions):
    """After resync (the caller's ADC timeout) a set of any cycle is taken, and counted."""
    import time

    from drivers.base import CardSpec

    srv, cli = sessions
    got = []
    with ZenohCards(cli, "X1", "P1") as drv:
        drv.adc_specs, drv.dac_specs = [CardSpec("adc", 0, "PCIe-16AI64SSC", 4, 16, 2048)], []
        drv.rate, drv.block = 2048, BLOCK
        drv.deliver_to(got.append)
        drv.activate()
        pub = srv.declare_publisher(wire.card_key("X1", "P1", "adc/0"))

        def send(cycle, until):
            frame = wire.encode_block(wire.ADC, 0, 2048, cycle, 0, np.zeros((BLOCK, 4), np.int32))
            deadline = time.monotonic() + 10
            pub.put(frame)
            while not until() and time.monotonic() < deadline:
                time.sleep(0.01)
            assert until(), (cycle, drv.stats)

        while not pub.matching_status.matching:
            time.sleep(0.01)
        send(1000, lambda: len(got) == 1)
        send(5000, lambda: drv.stats.out_of_sequence == 1)     # not the cycle that follows
        drv.resync("no set within 100 ms")
        send(5000, lambda: len(got) == 2)
        pub.undeclare()
    assert [s[0].cycle for s in got] == [1000, 5000]
    assert (drv.stats.timeouts, drv.stats.resyncs) == (1, 1)
    assert drv.stats.last_error == "no set within 100 ms"
