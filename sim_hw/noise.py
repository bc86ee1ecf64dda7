"""Streaming, seeded, multirate coloured-noise generation.

A :class:`NoiseBank` produces many independent Gaussian streams, each with
its own target amplitude spectral density, sample by sample at the world
rate, from 10 mHz (and below) to Nyquist at rates up to 65536 Hz.

How it is done
--------------
One FIR filter at 65536 Hz cannot shape a spectrum down to 10 mHz (it would
need millions of taps), and an IIR shaping filter of high order at that rate
loses its precision. So each stream is a cascade of *levels*: level ``j``
runs at ``rate / 4**j``, filters its own white noise with a short FIR
(``taps``) that carries the target ASD over about one band
``[0.05, 0.4] x its rate`` (crossfaded with the neighbouring levels by
complementary sin^2 / cos^2 weights in log frequency, so the powers add up
to the target), and is interpolated by 4 to the level above with a Kaiser
low-pass (flat to 0.4, stopped from 0.6 of the lower rate, ~80 dB). The
lowest level covers everything down to DC; below ``fmin`` the target rolls
off as ``(f/fmin)^2`` so that nothing drifts. Interpolation and FIR delays only shift the noise in
time: every output sample depends on random numbers up to its own instant,
so the generator is causal.

Reproducible whatever the block size: the white sample ``n`` of level ``j``
of a stream is a pure function of (seed, stream id, level, n) through a
counter-based generator (SplitMix64 hashing and the ziggurat method), and the filters
are stepped one sample at a time in compiled code, so any partition of the
same span yields bit-identical samples. The filter histories are filled at
start from the stream's own past (negative counters), so the output is
stationary from its first sample.
"""

from __future__ import annotations

import zlib

import numpy as np
from numba import njit
from scipy import signal

#: interpolation factor between levels
DECIM = 4
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True, inline="always")
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _ziggurat_tables(layers=256, r=3.6541528853610088, v=4.92867323399e-3):
    """Layer edges ``x`` and heights ``f(x) = exp(-x^2/2)`` of the normal ziggurat (Marsaglia and Tsang 2000).

    Layer 0 is the base strip below f(r) with the tail beyond r (its virtual
    width v / f(r) makes its area v); layer i >= 1 spans f(x[i]) .. f(x[i+1])
    over 0 .. x[i], area v; x[layers] = 0. ``r`` and ``v`` are the published
    constants for 256 layers, which close the stack at the curve's top.
    """
    x = np.zeros(layers + 1)
    x[0], x[1] = v / np.exp(-0.5 * r * r), r
    for i in range(1, layers - 1):
        x[i + 1] = np.sqrt(-2.0 * np.log(v / x[i] + np.exp(-0.5 * x[i] ** 2)))
    top = v / x[layers - 1] + np.exp(-0.5 * x[layers - 1] ** 2)
    assert abs(top - 1.0) < 1e-9, top  # the last layer reaches f(0) = 1
    return x, np.exp(-0.5 * x * x)


_ZX, _ZF = _ziggurat_tables()
_ZR = _ZX[1]


@njit(cache=True, inline="always")
def _uniform(h):
    """A double in [0, 1) from the top 53 bits of a 64-bit hash."""
    return (h >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _gauss(key, n):
    """Standard normal sample number ``n`` (int64, may be negative) of the stream ``key``.

    The ziggurat method (Marsaglia and Tsang 2000, 256 layers) on a
    counter-based generator: draw ``j`` of sample ``n`` is the SplitMix64
    hash of (key, n, j), so the sample is a pure function of (key, n). About
    99 % of samples take one hash, a multiply and a compare; the wedges and
    the tail (beyond 3.65) draw again.
    """
    s = key + np.uint64(n & 0x7FFFFFFFFFFFFFFF) * np.uint64(0x9E3779B97F4A7C15)
    j = np.uint64(0)
    while True:
        h = _mix(s ^ (j * np.uint64(0xD1B54A32D192ED03)))
        j += np.uint64(1)
        i = np.int64(h & np.uint64(0xFF))
        sign = 1.0 if (h >> np.uint64(8)) & np.uint64(1) else -1.0
        x = _uniform(h) * _ZX[i]
        if x < _ZX[i + 1]:
            return sign * x
        if i == 0:  # the tail beyond r (Marsaglia 1964): r + e1 / r, accepted when 2 e2 > (e1 / r)^2
            while True:
                u1 = 1.0 - _uniform(_mix(s ^ (j * np.uint64(0xD1B54A32D192ED03))))
                u2 = 1.0 - _uniform(_mix(s ^ ((j + np.uint64(1)) * np.uint64(0xD1B54A32D192ED03))))
                j += np.uint64(2)
                t = -np.log(u1) / _ZR
                if -2.0 * np.log(u2) > t * t:
                    return sign * (_ZR + t)
        y = _ZF[i] + _uniform(_mix(s ^ (j * np.uint64(0xD1B54A32D192ED03)))) * (_ZF[i + 1] - _ZF[i])
        j += np.uint64(1)
        if y < np.exp(-0.5 * x * x):
            return sign * x


@njit(cache=True)
def gauss_block(key, start, n):
    """``n`` standard normal samples of stream ``key`` from counter ``start``."""
    out = np.empty(n)
    for i in range(n):
        out[i] = _gauss(key, start + i)
    return out


#: output samples per pass of :func:`advance_streams`: bounds how far a level runs ahead of the one above it
_CHUNK = 64


@njit(cache=True)
def advance_streams(out, k0, keys, h, ntaps, gp, wring, yring):
    """Advance every stream by ``out.shape[0]`` samples from output index ``k0``.

    In passes of ``_CHUNK`` output samples, each level from the lowest up
    makes its new samples for the pass; the loops over streams are innermost
    and contiguous (``keys``, ``h``, the rings: streams last), so they
    vectorise while every sum keeps its order: the samples are the same
    whatever the block size. ``wring[j]`` holds level ``j``'s white samples
    (sample ``n`` at rows ``n % ntaps[j]`` and that plus ``ntaps[j]``, so that
    the last ``ntaps[j]`` samples are one run of rows, read without a
    modulo per tap), ``yring[j]`` likewise the outputs of level
    ``j + 1`` (sample ``b`` at row ``b % rows``).
    """
    n_out, n_s = out.shape
    n_lev = h.shape[0]
    m = gp.shape[1]
    ry = yring.shape[1]
    acc = np.empty(n_s)
    for c0 in range(k0, k0 + n_out, _CHUNK):
        c1 = min(c0 + _CHUNK, k0 + n_out)
        step = 1
        for _ in range(n_lev - 1):
            step *= DECIM
        for j in range(n_lev - 1, -1, -1):
            taps = ntaps[j]
            for n in range((c0 + step - 1) // step, (c1 + step - 1) // step):
                row = n % taps
                for s in range(n_s):
                    wring[j, row, s] = _gauss(keys[j, s], n)
                acc[:] = 0.0
                for i in range(taps):
                    hi, wi = h[j, i], wring[j, (n - i + taps) % taps]
                    for s in range(n_s):
                        acc[s] += hi[s] * wi[s]
                if j < n_lev - 1:
                    gph, b = gp[n % DECIM], n // DECIM
                    for i in range(m):
                        g, yi = gph[i], yring[j, (b - i + ry) % ry]
                        for s in range(n_s):
                            acc[s] += g * yi[s]
                if j > 0:
                    yring[j - 1, n % ry] = acc
                else:
                    out[n - k0] = acc
            step //= DECIM


def stream_id(name: str) -> int:
    """A stable integer for a stream name (CRC-32), so adding a stream leaves the others unchanged."""
    return zlib.crc32(name.encode())


def _key(seed, sid, level):
    """Counter-generator key of one (seed, stream, level), SplitMix64-hashed (numpy, wrapping uint64)."""
    with np.errstate(over="ignore"):
        z = (np.uint64(seed) * np.uint64(0xD1B54A32D192ED03)) ^ (np.uint64(sid) << np.uint64(20)) ^ np.uint64(level)
        z = z + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def interpolation_filter(taps_per_phase=48):
    """Low-pass of the by-4 interpolator (gain 4): flat to 0.1 of the output rate (after the level designs
    divide out its droop), below -144 dB from 0.15, and with double zeros at 1/4, 1/2 and 3/4.

    The attenuation must exceed the dynamic range of red spectra between a
    level's content and its images near multiples of the level's rate; the
    zeros (two 4-sample moving averages) null the images of its
    near-DC content, which is the strongest (the microseism in the ground).
    """
    kaiser = signal.firwin(DECIM * taps_per_phase, 0.125, window=("kaiser", 15.0), fs=1.0)
    box = np.ones(DECIM) / DECIM
    g = np.convolve(np.convolve(kaiser, box), box)
    return DECIM * np.concatenate([g, np.zeros((-len(g)) % DECIM)])


def _weights(f, r, top, bottom):
    """Power weight of a level of rate ``r``: rises over [0.05, 0.1] r, falls over [0.2, 0.4] r."""
    f = np.maximum(f, 1e-300)
    w = np.ones_like(f)
    if not bottom:
        x = np.clip(np.log2(f / (0.05 * r)), 0, 1)
        w *= np.sin(np.pi / 2 * x) ** 2
    if not top:
        x = np.clip(np.log2(f / (0.2 * r)), 0, 1)
        w *= np.cos(np.pi / 2 * x) ** 2
    return w


def levels_for(rate, fmin, taps):
    """Number of levels so that the lowest level's FIR resolves ``fmin`` (its bin rate/4^J/taps <= fmin)."""
    n = 1
    while rate / DECIM ** (n - 1) / taps > fmin:
        n += 1
    return n


class NoiseBank:
    """Independent Gaussian streams with given target ASDs, generated block by block.

    Parameters
    ----------
    asds : sequence of callable
        ``asd(f)`` for each stream: one-sided ASD (unit/rtHz) at frequencies ``f`` (Hz, array).
    names : sequence of str
        Stream names; with ``seed`` they fix the random numbers.
    rate : float
        Output sample rate, Hz.
    seed : int
    fmin : float
        Below this frequency each target rolls off as ``(f / fmin)^2`` from its value at ``fmin``
        (no DC content, so no drift and no images of a huge DC level).
    taps : sequence of (float, int), optional
        FIR length by level rate: ``(max_rate, taps)`` pairs, the first whose
        ``max_rate`` is at least the level's rate applies (odd lengths). The
        default gives 257 taps to every level at or below 1024 Hz (bands up
        to 410 Hz, where spectra matter), 65 up to 4096 Hz and 33 above,
        where the levels only shape the top octaves and run at the full rate.

    Notes
    -----
    ``bank(n)`` returns the next ``n`` samples as an array (n, streams); the
    same seed gives the same samples whatever sequence of ``n`` is asked for.
    """

    def __init__(self, asds, names, rate, seed=0, fmin=1e-3, taps=((1024, 257), (4096, 65), (np.inf, 33))):
        if len(asds) != len(names):
            raise ValueError(f"{len(asds)} ASDs for {len(names)} stream names")
        self.names = tuple(names)
        self.rate = float(rate)
        self.seed = int(seed)
        #: ``[k]``: the output index of the next sample (an array, which a compiled caller advances)
        self.counter = np.zeros(1, dtype=np.int64)
        n_lev = levels_for(rate, fmin, taps[0][1])
        self.levels = n_lev
        self.ntaps = np.array([next(t for r, t in taps if rate / DECIM**j <= r) for j in range(n_lev)],
                              dtype=np.int64)
        self.g = interpolation_filter()
        m = len(self.g) // DECIM
        n_s = len(asds)
        self.keys = np.array([[_key(seed, stream_id(nm), j) for nm in names] for j in range(n_lev)],
                             dtype=np.uint64).reshape(n_lev, n_s)
        width = int(self.ntaps.max())
        self._droop = [self._interp_droop(j) for j in range(n_lev)]
        self.h = np.zeros((n_lev, width, n_s))  # h[level, tap, stream]
        for s, a in enumerate(asds):
            for j, nt in enumerate(self.ntaps):
                self.h[j, :nt, s] = self._design(a, j, n_lev, nt, fmin)
        self.gp = np.ascontiguousarray(self.g.reshape(m, DECIM).T)  # gp[phase, i] = g[phase + 4 i]
        self.wring = np.zeros((n_lev, width, n_s))
        self.yring = np.zeros((n_lev, m + _CHUNK, n_s))
        self._warm_start(m)

    def _grid(self, j):
        return np.linspace(0, self.rate / DECIM**j / 2, 4097)

    def _interp_droop(self, j):
        """Magnitude of the interpolators level ``j``'s output passes through, on its design grid."""
        f = self._grid(j)
        out = np.ones_like(f)
        for i in range(j):
            out *= np.abs(signal.freqz(self.g / DECIM, worN=f, fs=self.rate / DECIM**i)[1])
        return out

    def _design(self, asd, j, n_lev, taps, fmin):
        r = self.rate / DECIM**j
        f = self._grid(j)
        target = np.asarray(asd(np.maximum(f, fmin)), dtype=float) * np.ones_like(f)
        target = target * np.minimum(f / fmin, 1.0) ** 2
        gain = target * np.sqrt(_weights(f, r, j == 0, j == n_lev - 1) * r / 2) / self._droop[j]
        return signal.firwin2(taps, f, gain, fs=r, window="hann")

    def _warm_start(self, m):
        """Fill the histories with the streams' own past: white samples and level outputs at negative indices."""
        n_lev, n_s = self.keys.shape
        ry = self.yring.shape[1]
        span = m * DECIM // (DECIM - 1) + 2
        for s in range(n_s):
            y_below = None  # outputs of level j+1 at indices -span .. -1
            for j in range(n_lev - 1, -1, -1):
                key = self.keys[j, s]
                taps = int(self.ntaps[j])
                w = gauss_block(key, -span - taps + 1, span + taps - 1)
                y = np.convolve(w, self.h[j, :taps, s], mode="valid")
                idx = np.arange(-span, 0)
                if y_below is not None:
                    tap = np.arange(m)[None, :]
                    hist = y_below[(idx // DECIM)[:, None] - tap + span]
                    y += np.sum(self.g[(idx % DECIM)[:, None] + DECIM * tap] * hist, axis=1)
                for i in range(1, taps):
                    self.wring[j, (-i) % taps, s] = w[-i]
                if j < n_lev - 1:
                    for i in range(1, m + 1):
                        self.yring[j, (-i) % ry, s] = y_below[-i]
                y_below = y

    def __call__(self, n: int) -> np.ndarray:
        """The next ``n`` samples of every stream, shape (n, streams)."""
        return self.fill(np.empty((int(n), len(self.names))))

    def fill(self, out: np.ndarray) -> np.ndarray:
        """Write the next ``out.shape[0]`` samples of every stream into ``out`` (C-contiguous rows); return it."""
        advance_streams(out, self.k, self.keys, self.h, self.ntaps, self.gp, self.wring, self.yring)
        self.counter[0] += out.shape[0]
        return out

    @property
    def k(self) -> int:
        """Samples of every stream made so far."""
        return int(self.counter[0])


@njit(cache=True)
def white_into(out, keys, start):
    """Fill ``out`` (n, len(keys)) with standard normal samples from counter ``start`` for each key."""
    for s in range(keys.shape[0]):
        for i in range(out.shape[0]):
            out[i, s] = _gauss(keys[s], start + i)


def stream_key(seed: int, name: str) -> np.uint64:
    """The counter-generator key of a white stream, from the seed and the stream's name."""
    return _key(seed, stream_id(name), 0xFFFF)
