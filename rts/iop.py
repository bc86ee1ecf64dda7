"""The IOP's sample-rate conversion between the cards and a slower model.

When the cards run ``N`` times faster than the model (the LIGO IOP at 65536 Hz
feeding a 4096 Hz model: N = 16), every ADC channel is filtered at the card
rate by a fixed two-section low-pass and the last of each N samples is the
model's input; every DAC channel is zero-padded to the card rate (the value,
then N - 1 zeros), filtered by the same low-pass and multiplied by N. The
coefficients are the RCG's (``src/include/controller.h``, biquad form, for
64K / N; used here for any card rate at the same ratio).

Both directions also do what the RCG does at the card boundary: ADC samples
beyond the overflow limit are counted per channel; DAC values are rounded
half away from zero, clipped to the limit and counted.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from filters.jit import compile_for

#: RCG down/up-sampling filters: ratio -> [gain, (a11, a12, c1, c2) x 2].
RCG_COEFFS = {
    2: (0.053628649721183, 0.2568759660371100, -0.3225906481359000, 1.2568801238621801,
        1.6774135096891700, -0.2061764045745400, -1.0941543149527400, 2.0846376586498803,
        2.1966597482716801),
    4: (0.054285975, 0.3890221, -0.17645085, -0.0417771600000001, 0.41775916, 0.52191125,
        -0.37884382, 1.52190741336686, 1.69347541336686),
    16: (0.010203728365, 0.8052941009065100, -0.0241751519071000, 0.3920490703701900,
         0.5612099784288400, 0.8339678987936501, -0.0376022631287799, -0.0131581721533700,
         0.1145865116421301),
    32: (0.010581064947739, 0.90444302586137004, -0.0063413204375699639,
         -0.056459743474659874, 0.032075154877300172, 0.92390910024681006,
         -0.0097523655540199261, 0.077383808424050127, 0.14238741130302013),
}

#: Overflow limits of the cards, by resolution (``cdsHardware.h``).
OVERFLOW_LIMIT = {16: 32760, 18: 131060, 20: 512240}


def rcg_sos(ratio: int) -> np.ndarray:
    """The RCG filter for ``ratio`` as scipy second-order sections (for responses).

    The biquad form's ``a11 a12 c1 c2`` map back to the direct form by
    inverting a11 = -a1 - 1, a12 = -a2 - a1 - 1, c1 = b1 - a1,
    c2 = b2 - a2 + b1 - a1; the gain goes on the first section.
    """
    c = RCG_COEFFS[ratio]
    rows = []
    for i in range(2):
        a11, a12, c1, c2 = c[1 + 4 * i: 5 + 4 * i]
        a1 = -a11 - 1.0
        a2 = -a12 - 1.0 - a1
        b1 = c1 + a1
        b2 = c2 + a2 - b1 + a1
        rows.append([1.0, b1, b2, 1.0, a1, a2])
    sos = np.array(rows)
    sos[0, :3] *= c[0]
    return sos


@nb.njit(cache=True)
def _biquad2(x, coef, hist):
    """The RCG's two-section biquad-form filter, one sample; ``hist`` is (4,)."""
    y = x * coef[0]
    for i in range(2):
        w = hist[2 * i]
        u = hist[2 * i + 1]
        new_w = y + coef[1 + 4 * i] * w + coef[2 + 4 * i] * u
        y = y + coef[3 + 4 * i] * w + coef[4 + 4 * i] * u
        hist[2 * i] = new_w
        hist[2 * i + 1] = w + u
    return y


@nb.njit(cache=True)
def _decimate(counts, ratio, coef, hist, limit, out, over):
    n = out.shape[0]
    nch = out.shape[1]
    over[:] = 0
    total = 0
    for i in range(n):
        for k in range(ratio):
            row = i * ratio + k
            for c in range(nch):
                v = counts[row, c]
                if v > limit or v < -limit:
                    over[c] += 1
                    total += 1
                if ratio == 1:
                    out[i, c] = v
                else:
                    out[i, c] = _biquad2(float(v), coef, hist[c])
    return total


@nb.njit(cache=True)
def _upsample(values, ratio, coef, hist, limit, out, over):
    n = values.shape[0]
    nch = values.shape[1]
    over[:] = 0
    total = 0
    for i in range(n):
        for k in range(ratio):
            row = i * ratio + k
            for c in range(nch):
                if ratio == 1:
                    x = values[i, c]
                else:
                    x = _biquad2(values[i, c] if k == 0 else 0.0, coef, hist[c]) * ratio
                x = x + 0.5 if x > 0.0 else x - 0.5
                if x != x:
                    x = 0.0
                if x > limit or x < -limit:
                    over[c] += 1
                    total += 1
                    x = limit if x > limit else -limit
                out[row, c] = int(x)
    return total


class Decimator:
    """ADC side of the IOP for one card: counts at the card rate to floats at the model rate.

    Parameters
    ----------
    ratio : int
        Card samples per model cycle (1, 2, 4, 16 or 32).
    channels : int
    bits : int
        ADC resolution, for the overflow limit.
    fraction_bits : int
        Extra binary digits of the counts below the card's LSB
        (:class:`drivers.base.CardSpec`); the limit scales by ``2**fraction_bits``.
    """

    def __init__(self, ratio: int, channels: int, bits: int = 16, fraction_bits: int = 0):
        if ratio != 1 and ratio not in RCG_COEFFS:
            raise ValueError(f"no RCG decimation filter for ratio {ratio} "
                             f"(expected 1 or one of {sorted(RCG_COEFFS)})")
        self.ratio = ratio
        self.coef = np.array(RCG_COEFFS.get(ratio, (1.0,) + (0.0,) * 8))
        self.hist = np.zeros((channels, 4))
        self.limit = OVERFLOW_LIMIT[bits] * 2**fraction_bits
        self.channels = channels
        self._over = np.zeros(channels, dtype=np.int64)
        self.total = 0

    def process(self, counts: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (n, channels) from ``counts`` (n * ratio, channels).

        Returns the overflows per channel (an array reused by the next call);
        their sum is left in ``self.total``.
        """
        self.total = _decimate(counts, self.ratio, self.coef, self.hist, self.limit, out,
                               self._over)
        return self._over

    def warm_up(self, counts: np.ndarray, out: np.ndarray) -> None:
        """Compile :meth:`process` for arguments like these, without processing them."""
        compile_for(_decimate, counts, self.ratio, self.coef, self.hist, self.limit, out,
                    self._over)


class Upsampler:
    """DAC side of the IOP for one card: model-rate floats to card-rate counts.

    Parameters are those of :class:`Decimator`, ``bits`` the DAC resolution.
    """

    def __init__(self, ratio: int, channels: int, bits: int = 16):
        if ratio != 1 and ratio not in RCG_COEFFS:
            raise ValueError(f"no RCG upsampling filter for ratio {ratio} "
                             f"(expected 1 or one of {sorted(RCG_COEFFS)})")
        self.ratio = ratio
        self.coef = np.array(RCG_COEFFS.get(ratio, (1.0,) + (0.0,) * 8))
        self.hist = np.zeros((channels, 4))
        self.limit = OVERFLOW_LIMIT[bits]
        self.channels = channels
        self._over = np.zeros(channels, dtype=np.int64)
        self.total = 0

    def process(self, values: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (n * ratio, channels, int32) from ``values`` (n, channels).

        Returns the overflows per channel (reused by the next call); their sum
        is left in ``self.total``.
        """
        self.total = _upsample(values, self.ratio, self.coef, self.hist, self.limit, out,
                               self._over)
        return self._over

    def warm_up(self, values: np.ndarray, out: np.ndarray) -> None:
        """Compile :meth:`process` for arguments like these, without processing them."""
        compile_for(_upsample, values, self.ratio, self.coef, self.hist, self.limit, out,
                    self._over)
