"""The two General Standards cards: PCIe-16AI64SSC (ADC) and PCIe-16AO16 (DAC).

The ADC turns volts at its input into two's-complement counts, saturating
at the converter's full scale and counting, per channel, every sample whose
magnitude exceeds the RCG's overflow limit (32760 for 16 bits). The GEMINI
cards sample at 200 kHz and the counts reach the model decimated; the
decimated samples carry more resolution than 16 bits, so the emulated card
delivers them with ``fraction_bits`` extra binary digits (one count is
LSB16 / 2**fraction_bits) and the 200 kHz quantization is represented by its
white noise at the model rate: its rounding's one-sided density,
``asd.adc_rounding_asd``, 69.6 nV/rtHz (the paper's 49 nV/rtHz is the
two-sided density of the same rounding, ``asd.adc_quantization_asd``).

The DAC takes counts, clips them to its 16-, 18- or 20-bit range (counting
clipped samples per channel) and holds each for one sample; its rounding
happened where the counts were made (the model). The AI-chassis watchdog
zeroes the outputs when no DAC block has arrived for ``watchdog`` seconds
and re-arms when blocks come back.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from drivers.base import CardSpec


_INT32 = np.iinfo(np.int32)


def int32_counts(counts) -> np.ndarray:
    """DAC counts as int32 (as on the wire): a wider value is beyond any converter's range, and clipped alike."""
    counts = np.asarray(counts)
    if counts.dtype == np.int32:
        return counts
    return np.clip(counts, _INT32.min, _INT32.max).astype(np.int32)


#: slots of a DAC card's state array: samples since its last block, watchdog tripped, trips
IDLE, TRIPPED, TRIPS = 0, 1, 2


@njit(cache=True)
def dac_output(counts, present, low, high, volts_per_count, watchdog, overflows, last, state, volts):
    """One DAC card's output volts over a block, written into ``volts`` (n, channels).

    Parameters
    ----------
    counts : int32 array (n, channels)
        The block; read only if ``present``.
    present : bool
        False: no block arrived, and the card holds its last output until
        ``watchdog`` samples have passed without one, then outputs zero.
    low, high : int
        The converter's range: counts beyond it are clipped and counted per
        channel in ``overflows``.
    volts_per_count : float
    watchdog : int
    overflows, last : int64 arrays (channels,)
        Clipped-sample counts, and the last output counts (both updated).
    state : int64 array
        ``[IDLE, TRIPPED, TRIPS]``, updated.
    """
    n, ch = volts.shape
    if present:
        for k in range(n):
            for c in range(ch):
                q = np.int64(counts[k, c])
                if q < low or q > high:
                    overflows[c] += 1
                    q = min(max(q, low), high)
                volts[k, c] = q * volts_per_count
                last[c] = q
        state[IDLE] = 0
        state[TRIPPED] = 0
        return
    idle = state[IDLE]
    for k in range(n):
        on = 1.0 if idle + k < watchdog else 0.0
        for c in range(ch):
            volts[k, c] = on * (last[c] * volts_per_count)
    state[IDLE] = idle + n
    if idle + n - 1 >= watchdog and not state[TRIPPED]:
        state[TRIPPED] = 1
        state[TRIPS] += 1


class AdcCard:
    """Volts to counts for one ADC card.

    Parameters
    ----------
    spec : drivers.base.CardSpec
    range_volts : float
        Input range, +- V.
    fraction_bits : int
        Extra binary digits below the converter's LSB in the delivered counts.
    overflow_limit : int
        RCG overflow limit in converter counts (32760 for 16 bits).
    """

    def __init__(self, spec: CardSpec, range_volts: float, fraction_bits: int, overflow_limit: int):
        self.spec = spec
        self.range = float(range_volts)
        self.fraction_bits = int(fraction_bits)
        scale = 2 ** self.fraction_bits
        full = 2 ** (spec.bits - 1)
        #: counts per volt at the card input
        self.counts_per_volt = full * scale / self.range
        self.limit = overflow_limit * scale
        self.low, self.high = -full * scale, (full - 1) * scale
        #: per-channel count of samples beyond +-overflow_limit since the last reset
        self.overflows = np.zeros(spec.channels, dtype=np.int64)

    def convert(self, volts: np.ndarray) -> np.ndarray:
        """Counts (int32, shape like ``volts``) for input voltages; saturates and counts overflows."""
        c = np.rint(volts * self.counts_per_volt)
        self.overflows += np.count_nonzero(np.abs(c) > self.limit, axis=0)
        return np.clip(c, self.low, self.high).astype(np.int32)

    def reset_overflows(self):
        """Clear the overflow counters (the RCG's ``_OVERFLOW_RESET``)."""
        self.overflows[:] = 0


class DacCard:
    """Counts to volts for one DAC card, with clipping and the AI-chassis watchdog.

    Parameters
    ----------
    spec : drivers.base.CardSpec
    range_volts : float
        Output range, +- V.
    watchdog_samples : int
        Samples without a DAC block after which the outputs are zeroed.
    """

    def __init__(self, spec: CardSpec, range_volts: float, watchdog_samples: int):
        self.spec = spec
        full = 2 ** (spec.bits - 1)
        self.low, self.high = -full, full - 1
        #: volts per count at the card output
        self.volts_per_count = float(range_volts) / full
        self.watchdog_samples = int(watchdog_samples)
        self.overflows = np.zeros(spec.channels, dtype=np.int64)
        self.last = np.zeros(spec.channels, dtype=np.int64)
        #: ``[IDLE, TRIPPED, TRIPS]`` (:func:`dac_output`); a world stepping its cards in
        #: compiled code shares this array, ``overflows`` and ``last`` with them
        self.state = np.zeros(3, dtype=np.int64)

    @property
    def tripped(self) -> bool:
        """True while the watchdog holds the outputs at zero."""
        return bool(self.state[TRIPPED])

    @property
    def trips(self) -> int:
        """How many times the watchdog has tripped."""
        return int(self.state[TRIPS])

    def output(self, counts, n: int) -> np.ndarray:
        """Output volts (n, channels) for one block of counts, or for ``None`` (no block arrived).

        Raises
        ------
        ValueError
            If the block's shape is not (n, channels).
        """
        volts = np.empty((n, self.spec.channels))
        present = counts is not None
        if present:
            counts = np.asarray(counts)
            if counts.shape != (n, self.spec.channels):
                raise ValueError(f"DAC{self.spec.index}: expected a block of shape ({n}, {self.spec.channels}),"
                                 f" got {counts.shape}")
            counts = int32_counts(counts)
        else:
            counts = np.zeros((0, 0), np.int32)
        dac_output(counts, present, self.low, self.high, self.volts_per_count, self.watchdog_samples,
                   self.overflows, self.last, self.state, volts)
        return volts

    def reset_overflows(self):
        """Clear the overflow counters."""
        self.overflows[:] = 0
