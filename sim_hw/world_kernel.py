"""The compiled per-block path of the world: noise, DAC cards, state step and ADC counts in one call.

:meth:`sim_hw.world.World.step` hands :func:`world_step` the DAC blocks of
the step and one table of the world's arrays (:data:`WORLD_ARRAYS`, packed
once by :class:`filters.packing.PackedArrays`). The kernel advances the
coloured-noise bank, turns each DAC card's block into volts (clipping,
holding, watchdog: :func:`sim_hw.cards.dac_output`), fills the input matrix
(ground velocity, held and linearly interpolated noises, white streams of
the counter-based generator), runs the exact state-space recursion of
:mod:`sim_hw.lti`, adds the ADC-input noise and converts to saturated counts
with per-channel overflow counts. Nothing per sample runs in the
interpreter, and a step costs one call whatever the world holds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from filters import packing as P
from sim_hw.cards import dac_output
from sim_hw.lti import step_split
from sim_hw.noise import advance_streams, white_into


#: rows the noise bank runs ahead of (and is kept behind) the world: the half-width of the derivative stencil
LOOKAHEAD = 2
#: fourth-order central difference of Z, offsets -2 .. 2 (times the rate): gain error (w T)^4 / 30
DERIVATIVE_STENCIL = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0


@njit(cache=True)
def ground_displacement(bank, mg, tilt_z, tilt_dst, tilt_k0, tilt_k1, rate):
    """Stage-0 displacement of every platform DOF at the bank's rows ``LOOKAHEAD .. len - 1 - LOOKAHEAD``.

    Each DOF is its mixture ``mg`` of the bank's ground streams; then the
    scenario tilt is added from the platform's own vertical motion: column
    ``tilt_dst[i]`` gains ``tilt_k0[i] Z + tilt_k1[i] dZ/dt`` of column
    ``tilt_z[i]``, the derivative a fourth-order central difference over the
    neighbouring rows (the bank runs ``LOOKAHEAD`` samples ahead of the world).
    """
    nr, nc = bank.shape[0], mg.shape[1]
    d = np.zeros((nr, nc))
    for r in range(nr):
        for c in range(nc):
            acc = 0.0
            for s in range(mg.shape[0]):
                acc += bank[r, s] * mg[s, c]
            d[r, c] = acc
    h = LOOKAHEAD
    out = np.empty((nr - 2 * h, nc))
    for r in range(h, nr - h):
        for c in range(nc):
            out[r - h, c] = d[r, c]
        for i in range(tilt_z.shape[0]):
            z = tilt_z[i]
            dz = 0.0
            for j in range(2 * h + 1):
                dz += DERIVATIVE_STENCIL[j] * d[r - h + j, z]
            out[r - h, tilt_dst[i]] += tilt_k0[i] * d[r, z] + tilt_k1[i] * dz * rate
    return out


#: the arrays of a world's table, in table order (:class:`filters.packing.PackedArrays`)
WORLD_ARRAYS = (
    ("x", np.float64, 1), ("bank_last", np.float64, 2), ("counter", np.int64, 1),
    ("bank_keys", np.uint64, 2), ("bank_h", np.float64, 3), ("bank_ntaps", np.int64, 1),
    ("bank_gp", np.float64, 2), ("bank_wring", np.float64, 3), ("bank_yring", np.float64, 3),
    ("mg", np.float64, 2), ("tilt_z", np.int64, 1), ("tilt_dst", np.int64, 1), ("tilt_k0", np.float64, 1),
    ("tilt_k1", np.float64, 1), ("gdot_cols", np.int64, 1), ("node_src", np.int64, 1),
    ("node_cols", np.int64, 1), ("dac_cols", np.int64, 1), ("dac_chan", np.int64, 1),
    ("in_keys", np.uint64, 1), ("in_sigma", np.float64, 1), ("in_cols", np.int64, 1),
    ("foh_cols", np.int64, 1), ("adc_keys", np.uint64, 1), ("jit_keys", np.uint64, 1),
    ("out_rows", np.int64, 1), ("out_cols", np.int64, 1), ("cpv", np.float64, 1), ("limit", np.float64, 1),
    ("low", np.float64, 1), ("high", np.float64, 1), ("adc_overflows", np.int64, 1),
    ("dac_cards", np.int64, 2), ("dac_vpc", np.float64, 1), ("dac_state", np.int64, 2),
    ("dac_overflows", np.int64, 1), ("dac_last", np.int64, 1), ("scalars", np.float64, 1),
    ("cc_p", np.int64, 1), ("cc_i", np.int64, 1), ("cc_v", np.float64, 1), ("gc_p", np.int64, 1),
    ("gc_i", np.int64, 1), ("gc_v", np.float64, 1), ("ll_p", np.int64, 1), ("ll_i", np.int64, 1),
    ("ll_v", np.float64, 1), ("s_col", np.int64, 1), ("s_row", np.int64, 1), ("s_off", np.int64, 1),
    ("s_val", np.float64, 1), ("yc_p", np.int64, 1), ("yc_i", np.int64, 1), ("yc_v", np.float64, 1),
    ("yl_p", np.int64, 1), ("yl_i", np.int64, 1), ("yl_v", np.float64, 1), ("d_p", np.int64, 1),
    ("d_i", np.int64, 1), ("d_v", np.float64, 1), ("adc_col0", np.int64, 1))
_AT = {name: k for k, (name, _, _) in enumerate(WORLD_ARRAYS)}
X, BANK_LAST, COUNTER, BANK_KEYS, MG, GDOT, DAC_CARDS, SCALARS, SYS0, OUTS0, ADC_KEYS = (
    _AT[a] for a in ("x", "bank_last", "counter", "bank_keys", "mg", "gdot_cols", "dac_cards", "scalars",
                     "cc_p", "yc_p", "adc_keys"))
ADC_COL0 = _AT["adc_col0"]
#: columns of ``dac_cards``, one row per DAC card: first buffer column, channels, range, watchdog
DAC_COL0, DAC_CHANNELS, DAC_LOW, DAC_HIGH, DAC_WATCHDOG = range(5)
#: entries of ``scalars``: sample rate, ADC-input noise sigma, jitter gain
SC_RATE, SC_ADC_SIGMA, SC_JITTER = range(3)
#: the table's free slots: core states and inputs of the split system
T_CORE = P.SLOTS * len(WORLD_ARRAYS)
T_INPUTS = T_CORE + 1
T_EXTRA = 2


@njit(cache=True)
def _dac_volts(t, n, dac, present):
    """Every DAC card's volts over the block, columns as the DAC buffer's."""
    cards, vpc, state = P.i64_2d(t, DAC_CARDS), P.f64_1d(t, DAC_CARDS + 1), P.i64_2d(t, DAC_CARDS + 2)
    overflows, last = P.i64_1d(t, DAC_CARDS + 3), P.i64_1d(t, DAC_CARDS + 4)
    volts = np.empty((n, dac.shape[1]))
    for i in range(cards.shape[0]):
        a = cards[i, DAC_COL0]
        b = a + cards[i, DAC_CHANNELS]
        v = np.empty((n, b - a))
        dac_output(dac[:, a:b], present[i] != 0, cards[i, DAC_LOW], cards[i, DAC_HIGH], vpc[i],
                   cards[i, DAC_WATCHDOG], overflows[a:b], last[a:b], state[i], v)
        volts[:, a:b] = v
    return volts


@njit(cache=True)
def _advance_bank(t, n):
    """The coloured-noise samples ``start - LOOKAHEAD .. start + n + LOOKAHEAD`` of the step's block."""
    last, counter = P.f64_2d(t, BANK_LAST), P.i64_1d(t, COUNTER)
    held = last.shape[0]
    fresh = np.empty((n, last.shape[1]))
    b = BANK_KEYS
    advance_streams(fresh, counter[0], P.u64_2d(t, b), P.f64_3d(t, b + 1), P.i64_1d(t, b + 2),
                    P.f64_2d(t, b + 3), P.f64_3d(t, b + 4), P.f64_3d(t, b + 5))
    counter[0] += n
    bank = np.empty((n + held, last.shape[1]))
    bank[:held] = last
    bank[held:] = fresh
    last[:] = bank[n:]
    return bank


@njit(cache=True)
def world_step(t, start, dac, present, counts, y):
    """Advance the world whose table is ``t`` by ``n = dac.shape[0]`` samples.

    :func:`world_inputs`, then :func:`world_respond`.

    Parameters
    ----------
    t : int64 array
        The world's table (:data:`WORLD_ARRAYS`, then the numbers of core
        states and of inputs).
    start : int
        Card cycle of the block's first sample (the white streams' counter).
    dac : int32 array (n, DAC channels)
        Every DAC card's block, the cards' channels side by side (``dac_cards``).
    present : uint8 array (DAC cards,)
        0 where a card's block did not arrive: its columns are not read.
    counts : int32 array (n * ADC channels,)
        Out: every ADC channel's counts; ADC column ``c`` of card ``i`` (the
        cards' columns side by side, from ``col0[i]``) at
        ``n col0[i] + k width_i + c - col0[i]``: each card's block one
        contiguous (n, width) run.
    y : float64 array (n, outputs)
        Out: the output rows (ADC channels' volts, then the truth).
    """
    u, adc_noise = world_inputs(t, start, dac.shape[0])
    world_respond(t, dac, present, u, adc_noise, counts, y)


@njit(cache=True)
def world_inputs(t, start, n):
    """What no DAC block moves in the next ``n`` samples; advances the noise bank.

    Returns ``(u, adc_noise)``: ground velocity, held and interpolated
    noises and white streams, as the rows ``0 .. n`` of the input matrix
    (the DAC columns zero); and the ADC-input noise and jitter of every ADC
    channel, volts (n, ADC channels). A step's first half: a card host may
    make it while it waits for the DAC blocks.
    """
    sc = P.f64_1d(t, SCALARS)
    rate = sc[SC_RATE]
    bank = _advance_bank(t, n)
    d = ground_displacement(bank, P.f64_2d(t, MG), P.i64_1d(t, MG + 1), P.i64_1d(t, MG + 2), P.f64_1d(t, MG + 3),
                            P.f64_1d(t, MG + 4), rate)  # samples start .. start + n
    g = GDOT
    gdot_cols, node_src, node_cols = P.i64_1d(t, g), P.i64_1d(t, g + 1), P.i64_1d(t, g + 2)
    in_keys, in_sigma, in_cols = P.u64_1d(t, g + 5), P.f64_1d(t, g + 6), P.i64_1d(t, g + 7)
    u = np.zeros((n + 1, t[T_INPUTS]))
    for k in range(n):
        for c in range(d.shape[1]):
            u[k, gdot_cols[c]] = (d[k + 1, c] - d[k, c]) * rate
    for k in range(n + 1):
        for i in range(node_src.shape[0]):
            u[k, node_cols[i]] = bank[k + LOOKAHEAD, node_src[i]]
    w = np.empty((n + 1, in_keys.shape[0]))
    white_into(w, in_keys, start)
    for k in range(n + 1):
        for i in range(in_keys.shape[0]):
            u[k, in_cols[i]] = w[k, i] * in_sigma[i]
    return u, _adc_noise(t, start, n, sc[SC_ADC_SIGMA], sc[SC_JITTER])


@njit(cache=True)
def world_respond(t, dac, present, u, adc_noise, counts, y):
    """A step's second half: the DAC blocks into ``u``, the state step, the ADC counts.

    Parameters are those of :func:`world_step` but ``start``, and ``u``,
    ``adc_noise`` what :func:`world_inputs` made for these samples
    (``adc_noise`` is overwritten).
    """
    n = dac.shape[0]
    x = P.f64_1d(t, X)
    n_inputs = t[T_INPUTS]
    volts = _dac_volts(t, n, dac, present)
    dac_cols, dac_chan = P.i64_1d(t, GDOT + 3), P.i64_1d(t, GDOT + 4)
    foh_cols = P.i64_1d(t, GDOT + 8)
    for k in range(n):
        for i in range(dac_cols.shape[0]):
            u[k, dac_cols[i]] = volts[k, dac_chan[i]]
    n_foh = foh_cols.shape[0]
    uf = np.empty((n, n_inputs + n_foh))
    for k in range(n):
        for i in range(n_inputs):
            uf[k, i] = u[k, i]
        for i in range(n_foh):
            uf[k, n_inputs + i] = u[k + 1, foh_cols[i]]
    s, o = SYS0, OUTS0  # split_system's arrays, then split_outputs': (indptr, indices, values) and the runs
    step_split(x, uf, y, t[T_CORE], P.i64_1d(t, s), P.i64_1d(t, s + 1), P.f64_1d(t, s + 2), P.i64_1d(t, s + 3),
               P.i64_1d(t, s + 4), P.f64_1d(t, s + 5), P.i64_1d(t, s + 6), P.i64_1d(t, s + 7),
               P.f64_1d(t, s + 8), P.i64_1d(t, s + 9), P.i64_1d(t, s + 10), P.i64_1d(t, s + 11),
               P.f64_1d(t, s + 12), P.i64_1d(t, o), P.i64_1d(t, o + 1), P.f64_1d(t, o + 2), P.i64_1d(t, o + 3),
               P.i64_1d(t, o + 4), P.f64_1d(t, o + 5), P.i64_1d(t, o + 6), P.i64_1d(t, o + 7),
               P.f64_1d(t, o + 8))
    _adc_counts(t, n, y, adc_noise, counts)


@njit(cache=True)
def _adc_noise(t, start, n, adc_sigma, jit_gain):
    """The ADC-input noise and the sampling jitter's error of every ADC channel over ``n`` samples, volts."""
    adc_keys, jit_keys = P.u64_1d(t, ADC_KEYS), P.u64_1d(t, ADC_KEYS + 1)
    n_adc = adc_keys.shape[0]
    wa = np.empty((n, n_adc))
    white_into(wa, adc_keys, start)
    wj = np.empty((n + 1, n_adc))
    white_into(wj, jit_keys, start - 1)
    v = np.empty((n, n_adc))
    for k in range(n):
        for c in range(n_adc):
            v[k, c] = wa[k, c] * adc_sigma + jit_gain * (wj[k + 1, c] - wj[k, c])
    return v


@njit(cache=True)
def _adc_counts(t, n, y, v, counts):
    """The channels' volts added to their noise ``v`` (in place), then saturated counts (overflows counted)."""
    a = ADC_KEYS
    out_rows, out_cols = P.i64_1d(t, a + 2), P.i64_1d(t, a + 3)
    cpv, limit, low, high = P.f64_1d(t, a + 4), P.f64_1d(t, a + 5), P.f64_1d(t, a + 6), P.f64_1d(t, a + 7)
    overflows = P.i64_1d(t, a + 8)
    for k in range(n):
        for i in range(out_rows.shape[0]):
            v[k, out_cols[i]] += y[k, out_rows[i]]
    card_col0 = P.i64_1d(t, ADC_COL0)
    for i in range(card_col0.shape[0] - 1):
        c0, c1 = card_col0[i], card_col0[i + 1]
        for k in range(n):
            for c in range(c0, c1):
                q = np.rint(v[k, c] * cpv[c])
                if abs(q) > limit[c]:
                    overflows[c] += 1
                counts[n * c0 + k * (c1 - c0) + c - c0] = np.int32(min(max(q, low[c]), high[c]))
