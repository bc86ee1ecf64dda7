"""The budget against the exact discrete-time closed loop the time domain runs.

:class:`models.linear_check.LinearLoop` composes the world's exact discrete
state space, the compiled models as the runners hold them after the
closing plan, the cards' scalings and the block delay, with every noise
source the world generates; deterministic, no statistics. Each budget term
of X1, pitch1, X1 - X2 and X_err must equal the sources it stands for.
"""

import numpy as np
import pytest

from models.budget import Budget
from models.inputs import BudgetInputs
from models.linear_check import QUANTITIES, LinearLoop, compare

F = np.logspace(-2, 2, 41)
#: 10 mHz to 10 Hz: every term within 0.2 % (the world's missing 4 nV/rtHz
#: AI-resistor noise is 3e-4 of the actuator term)
TOL = 2e-3
#: relative accuracy of a solved response: a part of X1 - X2 that is a
#: fraction r of X1's motion (1e-8 of it near 10 mHz) is a difference of two
#: responses and keeps about 1e-11 / r (the deviations measured track it, and
#: how many digits a machine's LAPACK keeps moves them by a factor of two)
SOLVE_ACCURACY = 1e-11
#: 10 to 100 Hz, the totals: the world's ground is the linear interpolation
#: of its samples, sinc^2(f/fs) below the budget's continuous ground (0.8 % at 100 Hz)
TOL_HIGH = 1e-2
#: a term is compared where it carries at least this fraction of the total ASD
SIGNIFICANT = 1e-2


@pytest.fixture(scope="module")
def loops():
    return {mode: LinearLoop(mode, F) for mode in ("et", "lgwa")}


@pytest.fixture(scope="module")
def budget(loops):
    lp = loops["et"]
    return Budget(BudgetInputs.from_world(rate=lp.rate, block=lp.block), f=F, as_run=True)


def _digits_lost(loops, budget, quantity, linear):
    """The tolerance a difference's row needs beyond TOL: its response solved as a small part of X1's."""
    if quantity != "X1-X2":
        return 0.0
    x1 = compare(loops["et"], "X1", budget)[-1].linear
    return SOLVE_ACCURACY * x1 / linear


@pytest.mark.parametrize("quantity", list(QUANTITIES))
def test_every_budget_term_is_the_exact_closed_loop(loops, budget, quantity):
    mode = QUANTITIES[quantity][0]
    rows = compare(loops[mode], quantity, budget)
    total = rows[-1]
    band = F <= 10.0
    for r in rows[:-2]:
        sig = band & (r.budget >= SIGNIFICANT * total.budget)
        tol = TOL + _digits_lost(loops, budget, quantity, r.linear)
        bad = sig & (np.abs(r.ratio - 1) > tol)
        assert not bad.any(), (f"{quantity} {r.term}: linear/budget = {r.ratio[bad]} at {F[bad]} Hz")
    other = rows[-2]
    assert np.all(other.linear <= 1e-3 * total.linear), f"{quantity}: sources the budget has no term for"
    tol = np.where(band, TOL, TOL_HIGH) + _digits_lost(loops, budget, quantity, total.linear)
    np.testing.assert_array_less(np.abs(total.ratio - 1), tol, err_msg=f"{quantity} total")


def test_the_difference_is_the_difference_of_the_platforms(loops):
    lp = loops["et"]
    d, x1, x2 = (lp.output(n).response for n in ("DIFF_X", "P1_X", "P2_X"))
    scale = np.abs(x1).max(axis=1, keepdims=True)
    np.testing.assert_allclose(d / scale, (x1 - x2) / scale, atol=1e-9)


def test_platform1_pitch_cancels_in_the_difference(loops):
    # both platforms' T360s read platform 1's pitch (platform 2 follows it
    # through the SPI pitch loop): in X1 - X2 its two paths nearly cancel,
    # far below their quadrature sum
    lp = loops["et"]
    x1 = lp.output("P1_X")
    d = lp.output("DIFF_X")
    p1_pitch = lambda s: s.platform == "P1" and s.dof == "RY"  # noqa: E731
    at = (F >= 0.02) & (F <= 0.15)
    assert np.all(d.group(p1_pitch)[at] < 0.2 * x1.group(p1_pitch)[at])


def test_the_loop_is_the_one_the_operator_closes(loops):
    # the safe snapshot and the closing plan leave platform 2's isolation X
    # bank without its boost beside the SPI loop, platform 1's boosted: the
    # budget "as run" says the same, and a boost would change X1 - X2 tenfold
    lp = loops["et"]
    boosted = Budget(BudgetInputs.from_world(rate=lp.rate, block=lp.block), f=F, as_run=False)
    total = compare(lp, "X1-X2", boosted)[-1]
    assert np.max(np.abs(total.ratio - 1)) > 0.5


@pytest.mark.slow
def test_the_block_delay_is_the_runners():
    # the block size sets the loop delay on both sides: with 8-sample blocks the
    # runners' delay changes the closed loop by percents at 1-10 Hz, and the
    # budget at the same block follows it
    f = np.logspace(-1, 1, 9)
    lp = LinearLoop("et", f, block=8)
    b = Budget(BudgetInputs.from_world(rate=lp.rate, block=8), f=f, as_run=True)
    b2 = Budget(BudgetInputs.from_world(rate=lp.rate, block=2), f=f, as_run=True)
    for quantity in ("X1", "X1-X2"):
        total = compare(lp, quantity, b)[-1]
        np.testing.assert_allclose(total.ratio, 1.0, atol=TOL, err_msg=quantity)
        other_block = compare(lp, quantity, b2)[-1]
        assert np.max(np.abs(other_block.ratio - 1)) > 10 * TOL, quantity
