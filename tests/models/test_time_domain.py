"""Time domain against frequency domain (issue 7, item 5), the CI version down to 0.1 Hz.

The full closed loop (world, both platform models, their foton files) runs in
process; the ASDs of the recorded X1, pitch1, X1 - X2 (world truth) and the
LGWA error signal (the model's blended X) must agree with the noise budget
computed for the same world, rate, block size and tilt scenario, as the
estimator reads it (``td_agreement.welch_expectation``): within 10 %
band-averaged wherever a band holds 20 or more independent bins, or within
4 sigma of the band's own scatter where that is wider (a 200 s record
holds 30 bins in the third of a decade around 0.2 Hz: 9 % scatter).
``scripts/long_run.py`` is the version down to 10 mHz.
"""

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy import signal
import pytest
from sim_hw.params import DEFAULT_WORLD, load_world

from models import td_agreement as td
from models.closed_loop import ClosedLoop
from models.write_foton import FOTON_DIR

RECORD_S = {"et": 200.0, "lgwa": 160.0}
#: after closing: the suspension rings down in Q/(pi f0) ~ 16 s and the boosts cross-fade over 10 s
SETTLE_S = 60.0
#: 50 s segments: a 16 s Hann window reads the maximal-tilt motion below 0.1 Hz into the 0.15-0.5 Hz
#: bands (estimator bias 1.3-4.5 on X1), 50 s keeps the bias within 8 % from 0.15 Hz
NPERSEG_S = 50.0
#: bands of a third of a decade: 20 or more independent bins from 0.15 Hz in 200 s
PER_DECADE = 3
FMIN, FMAX = 0.1, 30.0


def _closed_loop_run(mode: str, seconds: float):
    """One mode's closed loop: the recording, loops, watchdogs, rate, block and SPI banks' SWSTAT."""
    with ClosedLoop(mode, seed=11) as cl:
        cl.close_loops()
        cl.run(SETTLE_S, record=False)
        rec = cl.run(seconds)
        spi = {f"{r.model.prefix}{name}": (int(r.get(f"{r.model.prefix}{name}_SWSTAT")),
                                           len(r.program.fotonfile.modules[name].sections))
               for r in cl.runners.values() for name in r.program.filters if "_SPI_" in name}
        return rec, cl.loops_closed(), cl.watchdogs(), cl.rate, cl.block, spi


@pytest.fixture(scope="module")
def runs():
    # the two modes are independent and deterministic: one process each, on CI's two cores
    # (spawned: this process may hold Zenoh's threads, which a fork would copy mid-flight)
    with ProcessPoolExecutor(len(RECORD_S), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {mode: pool.submit(_closed_loop_run, mode, s) for mode, s in RECORD_S.items()}
        return {mode: f.result() for mode, f in futures.items()}


@pytest.mark.slow
@pytest.mark.parametrize("mode", list(RECORD_S))
def test_every_loop_stays_closed(runs, mode):
    rec, loops, wd, *_ = runs[mode]
    tripped = [pl for pl, s in wd.items() if s != 1]
    assert not tripped, f"{mode} mode: DAC watchdog tripped on {tripped} (WD_STATE {wd})"
    assert loops and all(loops.values()), {k: v for k, v in loops.items() if not v}


@pytest.mark.slow
def test_the_spi_boosts_are_engaged(runs):
    """Platform 2's closing sequence is longer than platform 1's: its SPI boosts must be sent too."""
    spi = runs["et"][5]
    assert spi, "no SPI bank in the ET-mode models"
    for name, (swstat, n_fm) in spi.items():
        assert swstat & ((1 << n_fm) - 1) == (1 << n_fm) - 1, f"{name}: SWSTAT {swstat:#x}, expected FM1-FM{n_fm} on"


@pytest.mark.slow
@pytest.mark.parametrize("quantity", list(td.QUANTITIES))
def test_measured_asd_agrees_with_the_budget(runs, quantity):
    chan, _, mode = td.QUANTITIES[quantity]
    rec, loops, wd, rate, block, _ = runs[mode]
    assert all(s == 1 for s in wd.values()), f"{mode} mode: a watchdog tripped, the loop was open: {wd}"
    b = td.make_budget(block, rate, FOTON_DIR)
    scenario = load_world(DEFAULT_WORLD).ground.tilt_scenario
    cmp = td.compare(rec[chan], rate, quantity, b, scenario, int(NPERSEG_S * rate), FMIN, FMAX,
                     per_decade=PER_DECADE)
    judged = [x for x in cmp.bands if x.tolerance is not None]
    assert len(judged) >= 7, f"{quantity}: only {len(judged)} bands with {td.MIN_BINS}+ independent bins"
    assert min(x.f_lo for x in judged) < 0.2, "the record does not reach 0.1-0.2 Hz with enough bins"
    assert sum(x.tolerance == td.TOLERANCE for x in judged) >= 2, "no band is held to the issue's 10 %"
    bad = [f"{x.centre:.3g} Hz: {x.ratio:.3f} (±{x.tolerance:.0%}, {x.bins:.0f} bins)" for x in cmp.failures()]
    assert not bad, f"{quantity}: measured/budget outside tolerance: " + "; ".join(bad)


def test_band_statistics_match_welch_on_white_noise():
    """On white noise of known PSD the band ratios scatter as 1/(2 sqrt(N)) of their independent bins."""
    fs, sigma = 256.0, 1.0
    x = np.random.default_rng(3).standard_normal(int(fs * 4000)) * sigma
    f, a, k_eff = td.welch_asd(x, fs, int(8 * fs))
    expected = sigma * np.sqrt(2 / fs)
    ratios, spread = [], []
    for lo, hi in zip(*td.bands(0.5, 50.0)):
        sel = (f >= lo) & (f < hi)
        n = k_eff * max(sel.sum() / td.HANN_ENBW, 1.0)
        ratios.append(np.sqrt(np.mean(a[sel] ** 2)) / expected)
        spread.append(1 / (2 * np.sqrt(n)))
    z = (np.array(ratios) - 1) / np.array(spread)
    assert abs(np.mean(ratios) - 1) < 0.01
    assert 0.5 < np.std(z) < 1.5  # the independent-bin count is the right order


def test_prewhitened_welch_recovers_a_steep_red_spectrum():
    """A spectrum falling as f^-8 above 0.1 Hz: the plain Hann estimate leaks it into the 1 Hz bins,
    the prewhitened one matches the filter's exact PSD (|H|^2 2 sigma^2 / fs plus the white floor)."""
    fs, floor = 64.0, 1e-6
    rng = np.random.default_rng(5)
    n = int(fs * 2000)
    sos = signal.butter(4, 0.1, fs=fs, output="sos")
    x = signal.sosfilt(sos, rng.standard_normal(n)) + floor * rng.standard_normal(n)

    def band_ratios(prewhiten):
        f, a, _ = td.welch_asd(x, fs, int(16 * fs), prewhiten=prewhiten)
        _, h = signal.sosfreqz(sos, worN=f, fs=fs)
        true_psd = (np.abs(h) ** 2 + floor**2) * 2 / fs
        return np.array([np.sqrt(np.mean(a[s] ** 2) / np.mean(true_psd[s]))
                         for s in ((f >= lo) & (f < hi) for lo, hi in zip(*td.bands(0.5, 20.0)))])

    assert band_ratios(0).max() > 1.3  # the leakage the prewhitening is for
    r = band_ratios(td.PREWHITEN_ORDER)
    assert np.all(np.abs(r - 1) < td.TOLERANCE), r


def test_welch_expectation_is_the_mean_of_the_estimate():
    """White noise: the expectation is its PSD; a steep red spectrum that the plain Hann estimate
    overestimates by leakage (above): the expectation predicts that overestimate band by band."""
    fs = 64.0
    f_model = np.logspace(-3, np.log10(fs / 2), 2000)
    f, e = td.welch_expectation(f_model, np.full_like(f_model, 2e-3), fs, int(16 * fs), prewhiten=0)
    assert np.allclose(e[2:-1], 4e-6, rtol=1e-9)  # (scipy does not double the Nyquist bin)

    rng = np.random.default_rng(5)
    n = int(fs * 2000)
    sos = signal.butter(4, 0.1, fs=fs, output="sos")
    floor = 1e-6
    x = signal.sosfilt(sos, rng.standard_normal(n)) + floor * rng.standard_normal(n)
    _, h = signal.sosfreqz(sos, worN=f_model, fs=fs)
    model = np.sqrt((np.abs(h) ** 2 + floor**2) * 2 / fs)
    bias = []
    for prewhiten in (0, td.PREWHITEN_ORDER):
        f, a, _ = td.welch_asd(x, fs, int(16 * fs), prewhiten=prewhiten)
        _, e = td.welch_expectation(f_model, model, fs, int(16 * fs), prewhiten=prewhiten)
        true = 10 ** np.interp(np.log10(np.maximum(f, 1e-3)), np.log10(f_model), np.log10(model))
        for lo, hi in zip(*td.bands(0.5, 20.0)):
            s = (f >= lo) & (f < hi)
            measured, expected = np.mean(a[s] ** 2), np.mean(e[s])
            assert abs(np.sqrt(measured / expected) - 1) < td.TOLERANCE, (prewhiten, lo, measured, expected)
            if prewhiten == 0:
                bias.append(np.sqrt(expected / np.mean(true[s] ** 2)))
    assert max(bias) > 1.3  # the leakage it accounts for


def test_tolerance_is_the_issues_where_the_record_allows_it():
    """±10 % from 20 bins, ±25 % at 10 mHz, never tighter than 4 sigma of the band's own scatter;
    none where the estimator reads the neighbours (bias beyond 10 %) or the bins are too few."""
    def band(f_lo, bins, bias=1.0):
        return td.BandRatio("X1", f_lo, f_lo * 1.47, 1.0, 1.0, bins, 1.0, bias)

    assert band(1.0, 400).tolerance == pytest.approx(td.TOLERANCE)
    assert band(1.0, 25).tolerance == pytest.approx(td.Z_SIGMA * 0.5 / 5)
    assert band(1.0, 19).tolerance is None
    assert band(0.008, 12).tolerance == pytest.approx(max(td.TOLERANCE_10MHZ, td.Z_SIGMA * 0.5 / np.sqrt(12)))
    assert band(0.008, 6400).tolerance == pytest.approx(td.TOLERANCE_10MHZ)
    assert band(1.0, 400, bias=1.2).tolerance is None
    assert band(1.0, 400).ok and not td.BandRatio("X1", 1.0, 1.47, 1.0, 1.0, 400, 1.11).ok
