"""The public per-block scheduling API: :class:`rts.runner.Pacer` and ``Runner.step(deadline=)``."""

import time

import pytest

from rts import diagnostics as D
from rts.runner import OverrunHalt, Pacer, wait_until
from tests.rts.conftest import small_model

FEC = "X1:FEC-11_"


def test_wait_until_returns_at_or_after_the_time_asked():
    t = time.perf_counter() + 0.002
    late = wait_until(t)
    assert late >= 0.0 and time.perf_counter() >= t
    assert wait_until(time.perf_counter() - 1.0) >= 1.0   # a time already past: at once, 1 s late


def test_pacer_deadlines_are_absolute_and_a_late_block_is_neither_skipped_nor_rerun():
    period = 1e-3
    t0 = time.perf_counter() + period
    p = Pacer(period, t0)
    for k in range(3):
        p.wait()
        assert p.due == t0 + k * period and p.deadline == t0 + (k + 1) * period
    time.sleep(5 * period)       # a block that ran five periods too long
    late = p.wait()
    # the next block is the next in sequence, due where it always was, started late
    assert p.due == t0 + 3 * period and late >= 3 * period
    assert p.k == 4


def test_pacer_refuses_a_period_that_is_not_positive():
    with pytest.raises(ValueError, match="Pacer period 0"):
        Pacer(0, 0.0)


def test_a_block_ending_after_its_deadline_is_an_overrun_and_before_it_is_not(make_runner):
    r = make_runner(clock="timer")
    assert r.step(deadline=time.perf_counter() + 60.0)
    assert r.diag.overruns == 0
    assert r.step(deadline=time.perf_counter() - 1e-3)
    assert r.diag.overruns == 1
    assert r.step()                        # no deadline given, timer clock: none
    assert r.diag.overruns == 1
    for _ in range(64):                   # past the second's end: the TIMING bit shows it
        r.step(deadline=time.perf_counter() + 60.0)   # (paced blocks could overrun on a busy CI)
    assert r.diag.overruns == 1 and r.get(FEC + "OVERRUN_CNT") == 1
    assert r.get(FEC + "STATE_WORD") & D.STATE_TIMING


def test_a_deadline_overrides_the_driver_clock_and_halt_policy_names_the_lateness(make_runner):
    r = make_runner(model=small_model(), clock="driver", overrun="halt")
    with pytest.raises(OverrunHalt, match=r"x1small: block at cycle \d+ ended \d+ us after its deadline"):
        r.step(deadline=time.perf_counter() - 0.01)
    assert r.diag.fe_status == D.FE_HALTED
