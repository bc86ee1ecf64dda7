"""The compiled cycle kernel: one numba function runs a model for a span of cycles.

A model is compiled (:mod:`rts.compiler`) into a program of op codes over a
flat signal array, and :func:`run_cycles` interprets that program cycle after
cycle. Because the program is data, every model runs through the same cached
machine code: there is no per-model compile, and loading a model costs
microseconds.

Program rows (``ops``, int64, one row per part in execution order) are
``[code, out, in, n_in, p, s, aux, _]``: ``out`` the first output signal,
``in``/``n_in`` a slice of ``idx`` (input signal numbers), ``p`` an offset in
the float parameters ``par``, ``s`` an offset in the integer state ``ist``,
``aux`` a part-specific number (ADC or DAC column, filter module, IPC slot,
output count).

Each cycle the delays (the first rows) present last cycle's input, the
parts run in dependency order, then the delays latch their inputs.

The runner calls the kernel through :class:`KernelArgs` and
:func:`run_packed`: one table of array addresses built once instead of
nineteen arguments checked and unboxed on every call.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from filters import packing as P
from filters.kernel import LAST_VALUE_SLOTS, NMF, module_step
from filters.ramp import NSLOTS, RAMPING, VAL, load_slots, update_slots

OP_ADC = 0
OP_FILTER = 1
OP_MATRIX = 2
OP_RAMP_MATRIX = 3
OP_SUM = 4
OP_CONST = 5
OP_EPICS_OUT = 6
OP_DELAY = 7
OP_IPC_TX = 8
OP_IPC_RX = 9
OP_DACKILL = 10
OP_DAC = 11

#: Test-point sources: a signal, or a filter module's IN1/IN2/EXC/OUT.
TP_SIGNAL = 0
TP_KINDS = {"IN1": 1, "IN2": 2, "EXC": 3, "OUT": 4}
_TP_SLOTS = np.array([LAST_VALUE_SLOTS[k] for k in TP_KINDS], dtype=np.int64)

#: DACKILL states, as the RCG's ``_STATE`` record shows them.
DK_FAULT = 0
DK_MONITOR = 1
DK_BYPASS = 2
#: DACKILL momentary requests (bits of its request word).
DK_REQ_RESET = 1
DK_REQ_PANIC = 2
DK_REQ_BPSET = 4

#: Layout of one ramp state in ``par``: the RCG's RampParamState, as ``filters.ramp`` keeps it.
RAMP_VAL = VAL
RAMP_ACTIVE = RAMPING
RAMP_SIZE = NSLOTS


@nb.njit(cache=True, error_model="numpy")
def run_cycles(ops, ndelay, idx, par, ist, sig, fst, cycle0, i0, i1, rate,
               adc, exc, ipc_in, ipc_ok, ipc_out, dac, tp_src, tp):
    """Run cycles ``i0`` to ``i1 - 1`` of a block whose first cycle is ``cycle0``.

    Parameters
    ----------
    ops, idx : int64 arrays
        The program and its input lists (see the module docstring).
    ndelay : int
        The first ``ndelay`` rows of ``ops`` are the delays.
    par : float64 array
        Parameters and float state: sum signs, matrix elements and ramps,
        EPICS values, delay registers, IPC last-good values, DACKILL limits.
    ist : int64 array
        Integer state: matrix load requests, DACKILL state, counters, IPC
        error counts.
    sig : float64 array
        The signals of the current cycle.
    fst : tuple
        The filter bank's state (``filters.kernel.ModuleBank.state``).
    cycle0 : int
        Model cycle (since the GPS epoch) of row 0 of the block arrays.
    i0, i1 : int
        Rows of the block to run.
    rate : int
        Model rate in Hz (matrix load rule, ramps, bypass timers).
    adc : float64 (n, n_adc)
        ADC values at the model rate, counts.
    exc : float64 (n, n_filters)
        Excitation added at each filter module's EXC.
    ipc_in : float64 (n, n_rx); ipc_ok : bool (n, n_rx)
        Received IPC samples and whether their sync word was the expected one.
    ipc_out : float64 (n, n_tx)
        IPC samples sent.
    dac : float64 (n, n_dac)
        DAC values computed, counts (before rounding and clipping).
    tp_src : int64 (n_tp, 2); tp : float64 (n, n_tp)
        Test points recorded each cycle: ``[TP_SIGNAL, signal]`` or
        ``[1..4, module]`` for a module's IN1, IN2, EXC, OUT.
    """
    nops = ops.shape[0]
    ntp = tp_src.shape[0]
    coef, hist, fmi, mi, mf, fg = fst
    for i in range(i0, i1):
        cycle = cycle0 + i
        for k in range(nops):
            code = ops[k, 0]
            out = ops[k, 1]
            a = ops[k, 2]
            n = ops[k, 3]
            p = ops[k, 4]
            s = ops[k, 5]
            aux = ops[k, 6]
            if code == OP_FILTER:
                # unsigned indices: no negative-index wraparound on the hot path
                ua = np.uint64(aux)
                sig[np.uint64(out)] = module_step(coef, hist, fmi, mi, mf, fg, ua,
                                                  sig[np.uint64(idx[np.uint64(a)])],
                                                  exc[np.uint64(i), ua])
            elif code == OP_MATRIX:
                for r in range(aux):
                    acc = 0.0
                    for c in range(n):
                        acc += par[p + r * n + c] * sig[idx[a + c]]
                    sig[out + r] = acc
            elif code == OP_RAMP_MATRIX:
                # par[p]: TRAMP; then per element a setting and a ramp state
                nel = aux * n
                if ist[s] != 0 and cycle % (rate // 16) == 10:
                    ist[s] = 0
                    for e in range(nel):
                        load_slots(par, p + 1 + nel + e * RAMP_SIZE, par[p + 1 + e], par[p],
                                   float(rate), 0.05 * rate)
                for r in range(aux):
                    acc = 0.0
                    for c in range(n):
                        g = update_slots(par, p + 1 + nel + (r * n + c) * RAMP_SIZE)
                        acc += g * sig[idx[a + c]]
                    sig[out + r] = acc
            elif code == OP_SUM:
                acc = 0.0
                up = np.uint64(p)
                ua = np.uint64(a)
                for c in range(np.uint64(n)):
                    acc += par[up + c] * sig[np.uint64(idx[ua + c])]
                sig[np.uint64(out)] = acc
            elif code == OP_ADC:
                sig[out] = adc[i, aux]
            elif code == OP_CONST:
                sig[out] = par[p]
            elif code == OP_EPICS_OUT:
                par[p] = sig[idx[a]]
            elif code == OP_DELAY:
                sig[out] = par[p]
            elif code == OP_IPC_TX:
                ipc_out[i, aux] = sig[idx[a]]
            elif code == OP_IPC_RX:
                if ipc_ok[i, aux]:
                    par[p] = ipc_in[i, aux]
                else:
                    ist[s] += 1
                sig[out] = par[p]
            elif code == OP_DACKILL:
                _dackill(ops, k, idx, par, ist, sig, rate)
            elif code == OP_DAC:
                dac[i, aux] = sig[idx[a]]
        # delays latch their input for the next cycle
        for k in range(ndelay):
            par[ops[k, 4]] = sig[idx[ops[k, 2]]]
        for j in range(ntp):
            kind = tp_src[j, 0]
            if kind == TP_SIGNAL:
                tp[i, j] = sig[tp_src[j, 1]]
            else:
                tp[i, j] = mf[tp_src[j, 1] * NMF + _TP_SLOTS[kind - 1]]


@nb.njit(cache=True, error_model="numpy")
def _dackill(ops, k, idx, par, ist, sig, rate):
    """One cycle of the DACKILL part in program row ``k``.

    (The row is read in place: slicing ``ops[k]`` would make an array view
    per call, whose reference counting costs more than the whole model.)

    ``ist[s]`` state, ``ist[s+1]`` bypass cycles left, ``ist[s+2]`` pending
    momentary requests, ``ist[s+3]`` trips counted; ``par[p]`` limit,
    ``par[p+1]`` bypass time (s), ``par[p+2]`` 1 when an ``ok`` input exists.
    The ``ok`` signal, when present, is the last entry of the input list.
    """
    out = ops[k, 1]
    a = ops[k, 2]
    n = ops[k, 3]
    p = ops[k, 4]
    s = ops[k, 5]
    nguard = ops[k, 6]
    limit = par[p]
    healthy = True
    if par[p + 2] != 0.0 and sig[idx[a + n - 1]] < 0.5:
        healthy = False
    if limit > 0.0:
        for c in range(nguard):
            if abs(sig[idx[a + c]]) > limit:
                healthy = False
    req = ist[s + 2]
    ist[s + 2] = 0
    if req & DK_REQ_PANIC:
        ist[s] = DK_FAULT
        ist[s + 3] += 1
    elif req & DK_REQ_BPSET:
        ist[s] = DK_BYPASS
        ist[s + 1] = int(par[p + 1] * rate)
    elif req & DK_REQ_RESET and ist[s] == DK_FAULT and healthy:
        ist[s] = DK_MONITOR
    if ist[s] == DK_BYPASS:
        ist[s + 1] -= 1
        if ist[s + 1] <= 0:
            ist[s] = DK_MONITOR
    if ist[s] == DK_MONITOR and not healthy:
        ist[s] = DK_FAULT
        ist[s + 3] += 1
    passing = ist[s] != DK_FAULT
    for c in range(nguard):
        sig[out + c] = sig[idx[a + c]] if passing else 0.0


# ---------------------------------------------------------------------- one-argument dispatch
# With run_cycles' 19 array arguments a numba call costs ~1.5 us, as much as 50
# filter modules' cycle. KernelArgs packs the arrays once (filters.packing);
# run_packed rebuilds them inside compiled code (no copy) and runs the same
# run_cycles, so the results are bit-identical.

_ARRAYS = (("ops", np.int64, 2), ("idx", np.int64, 1), ("par", np.float64, 1),
           ("ist", np.int64, 1), ("sig", np.float64, 1),
           ("coef", np.float64, 1), ("hist", np.float64, 1), ("fmi", np.int64, 1),
           ("mi", np.int64, 1), ("mf", np.float64, 1), ("g", np.float64, 1),
           ("adc", np.float64, 2), ("exc", np.float64, 2), ("ipc_in", np.float64, 2),
           ("ipc_ok", np.uint8, 2), ("ipc_out", np.float64, 2), ("dac", np.float64, 2),
           ("tp_src", np.int64, 2), ("tp", np.float64, 2))
#: table slots after the arrays': ndelay and rate
_T_NDELAY = P.SLOTS * len(_ARRAYS)
_T_RATE = _T_NDELAY + 1


@nb.njit(cache=True, error_model="numpy")
def run_packed(table, cycle0, i0, i1):
    """:func:`run_cycles` on the arrays a :class:`KernelArgs` table describes.

    Parameters
    ----------
    table : int64 array
        ``KernelArgs.table``.
    cycle0, i0, i1 : int
        As for :func:`run_cycles`.
    """
    t = table
    fst = (P.f64_1d(t, 5), P.f64_1d(t, 6), P.i64_1d(t, 7), P.i64_1d(t, 8), P.f64_1d(t, 9),
           P.f64_1d(t, 10))
    run_cycles(P.i64_2d(t, 0), t[_T_NDELAY], P.i64_1d(t, 1), P.f64_1d(t, 2), P.i64_1d(t, 3),
               P.f64_1d(t, 4), fst, cycle0, i0, i1, t[_T_RATE], P.f64_2d(t, 11), P.f64_2d(t, 12),
               P.f64_2d(t, 13), P.u8_2d(t, 14), P.f64_2d(t, 15), P.f64_2d(t, 16), P.i64_2d(t, 17),
               P.f64_2d(t, 18))


class KernelArgs:
    """The arguments of :func:`run_cycles`, packed once for :func:`run_packed`.

    Holds a reference to every array, so the addresses in :attr:`table`
    stay valid as long as this object lives. Arrays written in place (the
    runner's way: settings, ADC values, excitations) are seen by the next
    call; an array *replaced* by a new one needs a new KernelArgs.

    Parameters
    ----------
    ops, ndelay, idx, par, ist, sig, fst, rate, adc, exc, ipc_in, ipc_ok, ipc_out, dac, tp_src, tp
        As for :func:`run_cycles` (``ipc_ok`` as uint8 or bool); every array
        C-contiguous, of the dtype run_cycles expects.

    Raises
    ------
    ValueError
        An array of the wrong dtype, rank or layout (named).
    """

    def __init__(self, ops, ndelay, idx, par, ist, sig, fst, rate, adc, exc, ipc_in, ipc_ok,
                 ipc_out, dac, tp_src, tp):
        coef, hist, fmi, mi, mf, g = fst
        if ipc_ok.dtype == np.bool_:
            ipc_ok = ipc_ok.view(np.uint8)
        packed = P.PackedArrays(_ARRAYS, (ops, idx, par, ist, sig, coef, hist, fmi, mi, mf, g, adc,
                                          exc, ipc_in, ipc_ok, ipc_out, dac, tp_src, tp), extra=2)
        packed.table[_T_NDELAY] = ndelay
        packed.table[_T_RATE] = rate
        self.arrays = packed.arrays
        self.table = packed.table

    def run(self, cycle0: int, i0: int, i1: int) -> None:
        """Run cycles ``i0`` to ``i1 - 1`` of the block starting at model cycle ``cycle0``."""
        run_packed(self.table, cycle0, i0, i1)
