"""The world in the time domain: interface, determinism, plants, tilt coupling, floors."""

import numpy as np
import pytest
from scipy import signal

from sim_hw import asd
from sim_hw.world import World

from .conftest import quiet

G = 9.80665


def zeros(world, n):
    return {pl: [np.zeros((n, 16), np.int32)] for pl in world.platforms}


def tf_estimate(x, y, fs, seconds, diffs=2):
    """H1 estimate y/x; both differenced (TF unchanged) so low-frequency leakage stays out."""
    x, y = np.diff(x, diffs), np.diff(y, diffs)
    f, pxy = signal.csd(x, y, fs=fs, nperseg=int(fs * seconds))
    _, pxx = signal.welch(x, fs=fs, nperseg=int(fs * seconds))
    return f, pxy / pxx


def at(f, h, freqs):
    return np.array([h[np.argmin(abs(f - fr))] for fr in freqs])


def test_interface(params):
    w = World(params, rate=2048, seed=0)
    assert w.platforms == ["P1", "P2"] and w.rate == 2048
    adc, dac = w.cards("P1")
    assert adc[0].model == "PCIe-16AI64SSC" and adc[0].bits == 16 and adc[0].channels == 32
    assert dac[0].model == "PCIe-16AO16" and dac[0].bits == 20 and dac[0].channels == 16
    out = w.step(zeros(w, 4), 4)
    assert out["P1"][0].shape == (4, 32) and out["P1"][0].dtype == np.int32
    assert {"P1_X", "P2_RY", "DIFF_X", "P1_GND_Z"} <= set(w.truth) and w.truth["P1_X"].shape == (4,)
    cm = w.channel_map("P1")
    names = [e["name"] for e in cm["adc"]]
    assert names[:3] == ["T360_1_X", "T360_1_Y", "T360_1_Z"] and "SCI_1" in names and "SPI_X" not in names
    assert "SPI_X" in [e["name"] for e in w.channel_map("P2")["adc"]]
    t = cm["adc"][0]
    assert t["counts_per_unit"] == pytest.approx(2000 * 10 * 32768 * 2**params.adc.fraction_bits / 2.5)
    assert [e["name"] for e in cm["dac"]] == ["H1", "H2", "H3", "V1", "V2", "V3"]
    assert cm["dac"][0]["newtons_per_volt"] == pytest.approx(params.coil.kt / 12.23)
    with pytest.raises(KeyError, match="P3"):
        w.cards("P3")
    with pytest.raises(ValueError, match=r"P2 DAC0: expected a block of shape \(4, 16\)"):
        w.step({"P1": [np.zeros((4, 16), np.int32)], "P2": [np.zeros((4, 8), np.int32)]}, 4)
    assert w.cycle == 4  # refused before anything moved


def test_same_seed_same_counts_whatever_the_block_size(params):
    rng = np.random.default_rng(0)
    n = 600
    drive = rng.integers(-20000, 20000, size=(n, 16)).astype(np.int32)
    runs = []
    for sizes in ([n], [1, 2, 3, 64, 130, 400]):
        w = World(params, rate=512, seed=7)
        counts, truth, k = [], [], 0
        for m in sizes:
            out = w.step({"P1": [drive[k:k + m]], "P2": [drive[k:k + m]]}, m)
            counts.append(np.concatenate([out["P1"][0], out["P2"][0]], axis=1))
            truth.append(w.truth["DIFF_X"])
            k += m
        runs.append((np.concatenate(counts), np.concatenate(truth)))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])
    other = World(params, rate=512, seed=8).step(zeros(World(params, rate=512), n), n)
    assert not np.array_equal(other["P1"][0], runs[0][0][:, :32])


def test_a_step_prepared_ahead_gives_what_the_step_alone_gives(params):
    runs = []
    for ahead in (False, True):
        rng = np.random.default_rng(4)      # the same DAC blocks both times
        w = World(params, rate=2048, seed=3)
        counts = []
        for k in range(120):
            n = 2 if k < 80 else 16
            dac = {pl: [None if k % 7 == 3 else    # a missing block: the card holds its output
                        rng.integers(-30000, 30000, (n, 16)).astype(np.int32)]
                   for pl in w.platforms}
            if ahead:
                w.prepare(n)
            out = w.step(dac, n)
            counts.append(np.concatenate([out[pl][0] for pl in w.platforms], axis=1))
            counts.append(w.truth["DIFF_X"].view(np.int64)[:, None])
        runs.append(counts)
    assert all(np.array_equal(a, b) for a, b in zip(*runs))
    assert np.any(runs[0][-2] != 0)


def test_a_prepared_step_must_be_the_one_prepared(params):
    w = World(params, rate=2048, seed=3)
    w.prepare(4)
    with pytest.raises(ValueError, match="a step of 4 samples is prepared already"):
        w.prepare(4)
    with pytest.raises(ValueError, match="step of 2 samples at cycle 0: prepared for 4 samples at cycle 0"):
        w.step(zeros(w, 2), 2)
    w.step(zeros(w, 4), 4)
    assert w.cycle == 4
    w.prepare(2)     # one at a time again


def test_adc_floor_is_the_converters_rounding_one_sided(params):
    """69.6 nV/rtHz (5.5 pm/rtHz as T360 displacement at 1 Hz): sqrt(2) x the paper's two-sided 49 nV and 3.9 pm."""
    p = params.replace("adc", aa_resistor=0.0, whitening_noise=0.0, jitter=0.0)
    fs = 2048
    w = World(p, rate=fs, seed=1)
    counts = w.step(zeros(w, fs * 16), fs * 16)["P1"][0][:, -1]  # an unconnected channel
    volts = counts / w.channel_map("P1")["adc"][0]["counts_per_volt"]
    f, pxx = signal.welch(volts, fs=fs, nperseg=512)
    floor = np.sqrt(np.mean(pxx[(f > 1) & (f < 900)]))
    lsb = 5.0 / 2**16
    assert floor == pytest.approx(lsb / np.sqrt(6 * 200e3), rel=0.02)
    assert floor / np.sqrt(2) == pytest.approx(49e-9, rel=0.02)
    assert floor / np.sqrt(2) / (2000 * 2 * np.pi * 1.0) == pytest.approx(3.9e-12, rel=0.02)


def test_ground_path_plant_matches_its_transfer_function(params):
    p = quiet(params)
    fs = 64
    w = World(p, rate=fs, seed=2)
    w.step(zeros(w, fs * 60), fs * 60)
    w.step(zeros(w, fs * 400), fs * 400)
    for dof, i in (("X", 0), ("Z", 2), ("RY", 4)):
        f0, q = p.platform.f0[i], 1 / p.platform.loss_angle[i]
        f, h = tf_estimate(w.truth[f"P1_GND_{dof}"], w.truth[f"P1_{dof}"], fs, 100)
        w0 = 2 * np.pi * f0
        b, a, _ = signal.cont2discrete(([w0 / q, w0**2], [1, w0 / q, w0**2]), 1 / fs, method="foh")
        freqs = [0.1, 0.5, 1.0, 5.0, 8.0, 15.0]
        hd = signal.freqz(b.ravel(), a, worN=freqs, fs=fs)[1]
        np.testing.assert_allclose(at(f, h, freqs) / hd, 1, atol=0.01, err_msg=dof)
        # and, where sampling is negligible, the continuous plant of asd.py
        np.testing.assert_allclose(at(f, h, [0.1, 0.5]) / asd.p_gnd_viscous(np.array([0.1, 0.5]), f0, q), 1,
                                   atol=0.01)


@pytest.mark.parametrize("dof, coils", [("X", {"H2": 1, "H3": -1}), ("Y", {"H1": 1}), ("Z", {"V1": 1}),
                                        ("RX", {"V2": 1, "V3": -1}), ("RY", {"V1": 1}), ("RZ", {"H1": 1})])
def test_actuator_path_plant_matches_its_transfer_function(params, dof, coils):
    p = quiet(params, ground=False)
    fs = 64
    w = World(p, rate=fs, seed=3)
    geo = w.geometry
    i = ["X", "Y", "Z", "RX", "RY", "RZ"].index(dof)
    cm = w.channel_map("P1")["dac"]
    vpc = cm[0]["volts_per_count"]
    n = fs * 300
    drive = np.random.default_rng(1).integers(-100000, 100000, size=n)
    counts = np.zeros((n, 16), np.int32)
    lever = 0.0
    for name, sign in coils.items():
        c = geo.coil_names.index(name)
        counts[:, c] = sign * drive
        lever += sign * geo.coil_drive[i, c]
    w.step({"P1": [counts], "P2": [np.zeros_like(counts)]}, n)
    volts = drive * vpc
    f, h = tf_estimate(volts[:-1], w.truth[f"P1_{dof}"][1:], fs, 60, diffs=0)  # the DAC acts one sample later
    # independent continuous model: AI Butterworth, coil 1/(R + sL), k_t, lever, viscous plant; ZOH-discretised
    inertia = asd.dof_inertia(p)[i]
    w0, q = 2 * np.pi * p.platform.f0[i], 1 / p.platform.loss_angle[i]
    bai, aai = signal.butter(p.dac.ai_order, 2 * np.pi * p.dac.ai_corner, analog=True)
    r, L = 10 + 2.23, p.coil.inductance
    num = np.polymul(bai, [p.coil.kt * lever / inertia])
    den = np.polymul(np.polymul(aai, [L, r]), [1, w0 / q, w0**2])
    b, a, _ = signal.cont2discrete((num, den), 1 / fs, method="zoh")
    freqs = [0.2, 0.5, 1.0, 5.0, 10.0, 20.0]
    hd = signal.freqz(b.ravel(), a, worN=freqs, fs=fs)[1] * np.exp(2j * np.pi * np.array(freqs) / fs)
    np.testing.assert_allclose(at(f, h, freqs) / hd, 1, atol=0.01)
    # and, below resonance, the paper's actuator plant magnitude with k_t / R_tot
    lowf = abs(at(f, h, [0.2]))[0] / (p.coil.kt / r * abs(lever))
    assert lowf == pytest.approx(abs(asd.p_act_viscous(0.2, p.platform.f0[i], q, inertia)), rel=0.01)


def test_tilt_appears_in_horizontal_t360_as_g_over_w2(params):
    p = quiet(params).replace("ground", scale_horizontal=0.0)
    fs = 64
    w = World(p, rate=fs, seed=4)
    w.step(zeros(w, fs * 60), fs * 60)
    out = w.step(zeros(w, fs * 600), fs * 600)
    cm = w.channel_map("P1")["adc"]
    ix = [e["name"] for e in cm].index("T360_1_X")
    volts = out["P1"][0][:, ix] / cm[ix]["counts_per_volt"] / cm[ix]["gain"]
    # the channel is differenced once more than the tilt: the transfer left to estimate is flat in band
    # (the tilt image falls as 1/f, 10 % per Welch bin at 0.1 Hz, which biases a direct estimate by 2 %)
    f, h = tf_estimate(w.truth["P1_RY"][1:], np.diff(volts), fs, 100)
    f, h = f[1:], h[1:] / (1 - np.exp(-2j * np.pi * f[1:] / fs))
    freqs = np.array([0.1, 0.3, 0.6, 1.0])
    resp = asd.t360_displacement_response(freqs, p) * asd.butter_response(freqs, p.adc.aa_order, p.adc.aa_corner)
    apparent = at(f, h, freqs) / resp  # metres of apparent X per radian of tilt
    np.testing.assert_allclose(np.abs(apparent) / (G / (2 * np.pi * freqs) ** 2), 1, atol=0.01)
    np.testing.assert_allclose(np.real(apparent / np.abs(apparent)), 1, atol=0.01)  # sign: X reads +g/w^2 per +RY (−g RY in acceleration)


def whitening_prediction(p, fs, freqs):
    """What the sampled whitened channel is per sample of the plain one, derived without the world.

    The node noise enters first-order held, through the AA filter (plain) and
    then the whitening (white); scipy's ``foh`` discretisation of each path
    is exact for such an input, so the ratio of the two is the sampled-data
    response (it differs from the analog W(f) by the aliasing of the held
    input: 1e-3 in magnitude and -0.011 rad at 50 Hz, 512 Hz).
    """
    b_aa, a_aa = signal.butter(p.adc.aa_order, 2 * np.pi * p.adc.aa_corner, analog=True)
    num, den = b_aa, a_aa
    for z, pl in zip(p.whitening.zeros, p.whitening.poles):
        num, den = np.polymul(num, [1 / (2 * np.pi * z), 1]), np.polymul(den, [1 / (2 * np.pi * pl), 1])

    def sampled(b, a):
        bd, ad, _ = signal.cont2discrete((b, a), 1 / fs, method="foh")
        return signal.freqz(bd.ravel(), ad, worN=freqs, fs=fs)[1]
    return sampled(num, den) / sampled(b_aa, a_aa)


@pytest.mark.parametrize("seed", [5, 6])
def test_whitening_switch_and_its_response(params, seed):
    """The whitened channel is the plain one through W(f), whatever the seed.

    Both worlds run on the same seed, so the same T360 self-noise drives the
    plain and the whitened chain. The ADC-input noise is switched off: it is
    the same in both records and so sits on the estimator's input 25 dB below
    the self-noise near 5 Hz, where it alone scattered the Welch estimate by
    1-3 % from seed to seed (its floor is tested elsewhere). The unwhitened
    record is prewhitened by the bilinear image of W, so the ratio left to
    estimate is flat: |W| changes by 4-10 % across one 1/8 Hz bin below 5 Hz,
    and an estimate of W itself averages it over the window's main lobe.
    """
    fs, n = 512, 512 * 40
    still = params.replace("ground", scale_horizontal=0.0, scale_vertical=0.0)  # T360 self-noise only: no leakage
    still = still.replace("adc", converter_rate=1e16, whitening_noise=0.0, aa_resistor=0.0, jitter=0.0)
    on = World(still.replace("whitening", engaged=True), rate=fs, seed=seed)
    off = World(still.replace("whitening", engaged=False), rate=fs, seed=seed)
    ix = [e["name"] for e in on.channel_map("P1")["adc"]].index("T360_2_X")
    a = on.step(zeros(on, n), n)["P1"][0][:, ix].astype(float)
    b = off.step(zeros(off, n), n)["P1"][0][:, ix].astype(float)
    wz, wp = 2 * np.pi * np.array(params.whitening.zeros), 2 * np.pi * np.array(params.whitening.poles)
    bilinear = signal.zpk2sos(*signal.bilinear_zpk(-wz, -wp, np.prod(wp) / np.prod(wz), fs))
    f, h = tf_estimate(signal.sosfilt(bilinear, b)[fs * 20:], a[fs * 20:], fs, 8, diffs=0)
    freqs = np.array([0.5, 2.0, 5.0, 20.0, 50.0])
    got = at(f, h, freqs) * signal.sosfreqz(bilinear, worN=freqs, fs=fs)[1]
    want = asd.whitening_response(freqs, params.whitening.zeros, params.whitening.poles)
    np.testing.assert_allclose(np.abs(got / want), 1, atol=0.01)
    np.testing.assert_allclose(np.angle(got / want), 0, atol=0.02)
    exact = whitening_prediction(still, fs, freqs)
    np.testing.assert_allclose(np.abs(got / exact), 1, atol=1e-3)
    np.testing.assert_allclose(np.angle(got / exact), 0, atol=1e-3)
    assert on.channel_map("P1")["adc"][ix]["whitening"]["engaged"] is True
    # switching at run time selects the whitened output of the same running stage
    late = World(still.replace("whitening", engaged=False), rate=fs, seed=seed)
    late.step(zeros(late, 1000), 1000)
    late.set_whitening("P1", "T360_2_X", True)
    c = late.step(zeros(late, 500), 500)["P1"][0][:, ix]
    assert np.array_equal(c, a[1000:1500].astype(np.int32))
    with pytest.raises(KeyError, match="COBRI_H1"):
        late.set_whitening("P1", "COBRI_H1", True)


def test_card_options_and_optional_tiltmeter(params):
    p = params.replace("dac", bits=16).replace("adc", channels=64, range=10.0).replace("tiltmeter", enabled=False)
    w = World(p, rate=512, seed=0)
    adc, dac = w.cards("P1")
    assert adc[0].channels == 64 and dac[0].bits == 16
    cm = w.channel_map("P1")
    assert cm["dac"][0]["volts_per_count"] == pytest.approx(10 / 32768)
    assert cm["adc"][0]["counts_per_volt"] == pytest.approx(32768 * 2**p.adc.fraction_bits / 10.0)
    assert not any(e["kind"] == "tiltmeter" for e in cm["adc"])
    assert w.step(zeros(w, 8), 8)["P1"][0].shape == (8, 64)


def test_cobri_spi_and_tiltmeter_read_the_truth(params):
    """Each displacement sensor reads its geometric combination of the truth (AA at 10 kHz: 16 us of lag)."""
    p = quiet(params)
    fs = 64
    w = World(p, rate=fs, seed=6)
    n = fs * 200
    out = w.step(zeros(w, n), n)
    t = w.truth
    dofs = ["X", "Y", "Z", "RX", "RY", "RZ"]
    rel = np.array([t[f"P1_{d}"] - t[f"P1_GND_{d}"] for d in dofs])
    expected = {("P1", "COBRI_V2"): w.geometry.cobri_sensing[4] @ rel,
                ("P1", "COBRI_H3"): w.geometry.cobri_sensing[2] @ rel,
                ("P1", "TILT_RY"): t["P1_RY"],
                ("P2", "SPI_X"): t["DIFF_X"], ("P2", "SPI_RY"): t["DIFF_RY"]}
    for (pl, name), want in expected.items():
        e = {c["name"]: c for c in w.channel_map(pl)["adc"]}[name]
        got = out[pl][0][:, e["channel"]] / e["counts_per_volt"] / e["volts_per_unit"]
        got, want = np.diff(got[fs * 20:]), np.diff(want[fs * 20:])  # drop the slow drift before comparing
        assert np.std(got - want) < 2e-3 * np.std(want), name


def _dlsim(lm, cols, rows, u, x0=None):
    """The description's recursion, stepped by scipy (not the world's kernel), for held inputs ``cols``."""
    dt = 1.0 / lm.rate
    _, y, _ = signal.dlsim((lm.phi, lm.gamma[:, cols], lm.c[rows], lm.d[np.ix_(rows, cols)], dt), u, x0=x0)
    return y


def test_linear_model_gives_the_response_to_a_dac_step(params):
    # the same seed with and without a step on P1's coil H1 (along Y at +X): the difference of
    # the truth is the description's response to those DAC volts, and the ADC
    # counts differ by it to within the two roundings (one count)
    fs, n, step = 256, 768, 1000
    worlds = [World(params, rate=fs, seed=5) for _ in range(2)]
    drive = zeros(worlds[1], n)
    drive["P1"][0][:, 0] = step
    adc = [w.step(blocks, n) for w, blocks in zip(worlds, (zeros(worlds[0], n), drive))]
    lm = worlds[0].linear_model()
    col = lm.dac_inputs["P1"][0]
    u = np.full((n, 1), step * lm.dac_volts_per_count["P1"])
    names = ["P1_Y", "P1_RZ", "P1_X", "P2_Y", "DIFF_Y"]
    want = _dlsim(lm, [col], [lm.truth_row(nm) for nm in names], u)
    for i, nm in enumerate(names):
        got = worlds[1].truth[nm] - worlds[0].truth[nm]
        scale = max(np.abs(want[:, i]).max(), 1e-30)
        np.testing.assert_allclose(got / scale, want[:, i] / scale, rtol=0, atol=1e-9, err_msg=nm)
    assert np.all(np.abs(want[:, :2]).max(axis=0) > 0)
    assert not np.any(want[:, 2:4])  # H1 pushes P1 along Y and about Z: not along X, not P2
    assert not any(w.adc_overflows("P1")[0].any() for w in worlds)
    chans = [ch for ch in lm.adc_channels if ch.platform == "P1" and ch.name in ("T360_1_Y", "COBRI_H1")]
    volts = _dlsim(lm, [col], [ch.row for ch in chans], u)
    for ch, v in zip(chans, volts.T):
        counts = adc[1]["P1"][ch.card][:, ch.channel].astype(float) - adc[0]["P1"][ch.card][:, ch.channel]
        expected = v * lm.adc_counts_per_volt["P1"]
        assert np.abs(expected).max() > 1000, ch.name
        assert np.all(np.abs(counts - expected) <= 1.0), ch.name


def test_linear_model_gives_the_ground_path_and_the_scenario_tilt(params):
    # no instrument, coil or excess-tilt noise: the platforms move with the ground
    # alone, so the truth follows the description driven by the held velocity of
    # the world's own ground displacement, and the tilt is the description's
    # stencil applied to the world's Z
    p = quiet(params).replace("coil", driver_noise=0.0).replace("ground", tilt_scenario="minimal",
                                                                   excess_corner=0.0)
    fs, n = 256, 768
    w = World(p, rate=fs, seed=9)
    w.step(zeros(w, n + 1), n + 1)
    truth, lm = w.truth, w.linear_model()
    gnd = np.stack([truth[f"{pl}_GND_{d}"] for pl in w.platforms for d in ("X", "Y", "Z", "RX", "RY", "RZ")], 1)
    names = ["P1_X", "P1_RY", "P2_Z", "DIFF_RY"]
    x0 = np.zeros(lm.phi.shape[0])
    dofs = [(pl, d) for pl in w.platforms for d in ("X", "Y", "Z", "RX", "RY", "RZ")]
    for (pl, d), g in zip(dofs, gnd[0]):  # at rest on the ground of sample 0: each truth row reads one state
        for nm in (f"{pl}_{d}", f"{pl}_GND_{d}"):
            (state,) = np.flatnonzero(lm.c[lm.truth_row(nm)])
            x0[state] = g
    u = np.diff(gnd, axis=0) * fs
    want = _dlsim(lm, list(lm.ground_velocity_inputs), [lm.truth_row(nm) for nm in names], u, x0)
    for i, nm in enumerate(names):
        got = truth[nm][:n]
        scale = np.abs(want[:, i]).max()
        np.testing.assert_allclose(got / scale, want[:, i] / scale, rtol=0, atol=1e-9, err_msg=nm)
    h = lm.lookahead
    for t in lm.tilt:
        z = gnd[:, t.z_dof]
        dz = np.convolve(z, lm.stencil[::-1], mode="valid") * fs  # sample k from k - h .. k + h
        tilt = t.k_z * z[h:-h] + t.k_dz * dz
        np.testing.assert_allclose(gnd[h:-h, t.tilt_dof], tilt, rtol=1e-9, atol=1e-9 * np.abs(tilt).max() + 1e-300)
    assert any(t.k_dz for t in lm.tilt) and np.abs(gnd[:, 4]).max() > 0
