"""The compiled kernel: many standard filter modules in flat arrays.

`ModuleBank` holds the whole state of ``n`` filter modules in a handful of
contiguous numpy arrays; `fm_step` advances one module by one sample, exactly
as ``filterModuleD2`` in the RCG's ``include/drv/fm10Gen.c`` does, and can be
called from another ``@njit`` function with ``bank.state`` passed through;
`module_step` is the same on the six arrays, for a caller such as the
runner's cycle kernel that unpacks the state once per block rather than once
per module call. Python touches the state only between blocks, through
``bank.write`` / ``bank.read`` (the RCG records) and ``bank.load``.

Numbers the RCG keeps in single precision stay single here: GAIN, OFFSET,
TRAMP and LIMIT as the front end sees them (``FM_OP_IN`` holds floats), the
comparison of switching types 3 and 4, and the OUT16 value.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from filters import records as R
from filters.ramp import ramp_load, ramp_update
from filters.records import RecordError
from filters.sos import BIQUAD, form_code, online_to_biquad

#: SWSTAT's source bits in the request word, and the SWSTAT bit each sets
_SWSTAT_SOURCE = np.array(R.SWSTAT_SOURCE, dtype=np.int64)
_SWSTAT_WEIGHTS = np.int64(1) << np.arange(len(R.SWSTAT_SOURCE), dtype=np.int64)

NFM = 10
MAX_SOS = 10
NCOEF = 1 + 4 * MAX_SOS
NHIST = 2 * MAX_SOS

# per-FM integers
FI_NSOS, FI_STYPE, FI_RAMP, FI_TIMEOUT, FI_CNT = range(5)
NFI = 5
# per-module integers
MI_REQ, MI_RT, MI_FORM = range(3)
NMI = 3
# per-module floats
(MF_GAIN, MF_OFFSET, MF_TRAMP, MF_LIMIT,
 MF_G_VAL, MF_G_REQ, MF_G_DXPREV, MF_G_DXMAX, MF_G_DDXMAX, MF_G_RAMPING,
 MF_O_VAL, MF_O_REQ, MF_O_DXPREV, MF_O_DXMAX, MF_O_DDXMAX, MF_O_RAMPING,
 MF_DEC0, MF_DEC1, MF_DEC2, MF_DEC3,
 MF_IN1, MF_EXC, MF_IN2, MF_OUT, MF_OUTPUT, MF_OUT16) = range(26)
NMF = 26
#: where the last value of each test point and readback sits: state[4][m * NMF + slot]
LAST_VALUE_SLOTS = {"IN1": MF_IN1, "EXC": MF_EXC, "IN2": MF_IN2, "OUT": MF_OUT,
                    "OUTPUT": MF_OUTPUT, "OUT16": MF_OUT16}
# bank-wide floats
G_FS, G_MINACC, G_DEC = 0, 1, 2
NG = G_DEC + 9
_U1, _U2, _U3, _U4 = np.uint64(1), np.uint64(2), np.uint64(3), np.uint64(4)
_U_NFM, _U_NFI, _U_NCOEF, _U_NHIST = np.uint64(NFM), np.uint64(NFI), np.uint64(NCOEF), np.uint64(NHIST)
_U_FI_NSOS, _U_FI_STYPE, _U_FI_RAMP, _U_FI_TIMEOUT, _U_FI_CNT = (np.uint64(v) for v in range(NFI))
_U5, _U_NMI, _U_NMF = np.uint64(5), np.uint64(NMI), np.uint64(NMF)
_U_MI_REQ, _U_MI_RT, _U_MI_FORM = (np.uint64(v) for v in (MI_REQ, MI_RT, MI_FORM))
(_U_MF_GAIN, _U_MF_OFFSET, _U_MF_TRAMP, _U_MF_LIMIT, _U_MF_G_VAL, _U_MF_O_VAL, _U_MF_DEC0,
 _U_MF_IN1, _U_MF_EXC, _U_MF_IN2, _U_MF_OUT, _U_MF_OUTPUT, _U_MF_OUT16) = (
    np.uint64(v) for v in (MF_GAIN, MF_OFFSET, MF_TRAMP, MF_LIMIT, MF_G_VAL, MF_O_VAL, MF_DEC0,
                           MF_IN1, MF_EXC, MF_IN2, MF_OUT, MF_OUTPUT, MF_OUT16))

# The fixed two-section filter behind OUT16, in fm10Gen.c's iir_filter layout
# (gain, then a1 a2 b1 b2 per section, run in direct form II). Values copied
# from advLigoRTS src/include/drv/fm10Gen.c: twoKAvgCoeff for SERVO2K/SERVO4K,
# sixteenKAvgCoeff for 16K and faster models.
TWO_K_AVG = (7.705446e-9,
             -1.97673337437048, 0.97695747524900, 2.00000006227141, 1.00000000659235,
             -1.98984125831661, 0.99039139954634, 1.99999993772859, 0.99999999340765)
SIXTEEN_K_AVG = (1.9084759e-12,
                 -1.99708675982420, 0.99709029700517, 2.00000005830747, 1.00000000739582,
                 -1.99878510620232, 0.99879373895648, 1.99999994169253, 0.99999999260419)


def decimation_coefficients(fs: float) -> tuple:
    """The OUT16 decimation filter the RCG compiles in for a model rate.

    Parameters
    ----------
    fs : float
        Model rate in Hz.

    Returns
    -------
    tuple of 9 floats
        ``twoKAvgCoeff`` below 16384 Hz, ``sixteenKAvgCoeff`` from 16384 Hz up.
    """
    return TWO_K_AVG if fs < 16384 else SIXTEEN_K_AVG


@njit(cache=True, error_model="numpy", inline="always")
def fm_step(state, m, x, exc):
    """Advance filter module ``m`` by one sample, as the RCG's filterModuleD2.

    Parameters
    ----------
    state : tuple of numpy.ndarray
        ``ModuleBank.state``.
    m : int
        Module slot.
    x : float
        IN1, the module's input this cycle.
    exc : float
        EXC, the excitation, added whatever the INPUT switch.

    Returns
    -------
    float
        The module's _OUTPUT: 0 with OUTPUT off, the last value under HOLD.
        IN1, EXC, IN2, OUT, OUTPUT and OUT16 are left in the state.
    """
    coef, hist, fmi, mi, mf, g = state
    return module_step(coef, hist, fmi, mi, mf, g, m, x, exc)


@njit(cache=True, error_model="numpy", inline="always")
def module_step(coef, hist, fmi, mi, mf, g, m, x, exc):
    """`fm_step` on the bank's six arrays, for a caller that unpacked ``state`` once.

    Parameters
    ----------
    coef, hist, fmi, mi, mf, g : numpy.ndarray
        The arrays of ``ModuleBank.state``, in its order.
    m : int
    x, exc : float

    Returns
    -------
    float
        The module's _OUTPUT, as `fm_step`.
    """
    # No array is rebound and no function taking arrays is called in here, and
    # nothing can raise (error_model="numpy"): numba then emits no reference
    # counting in here, which otherwise costs ~100 ns a call. Inlined into the
    # caller (numba IR inlining), a loop over modules runs within ~10 % of C.
    # Every index is unsigned (numba then skips its negative-index
    # wraparound on each access); uint64 mixed with int64 would give a float.
    fs = g[G_FS]
    um = np.uint64(m)
    mb = um * _U_NMI
    fb = um * _U_NMF
    req = mi[mb + _U_MI_REQ]
    rt = mi[mb + _U_MI_RT]
    form = mi[mb + _U_MI_FORM]

    mf[fb + _U_MF_IN1] = x
    mf[fb + _U_MF_EXC] = exc
    v = exc
    if req & 0x4:
        v += x
    mf[fb + _U_MF_IN2] = v

    tramp = mf[fb + _U_MF_TRAMP]
    if req & 0x8:
        target = mf[fb + _U_MF_OFFSET]
    else:
        target = 0.0
    o = fb + _U_MF_O_VAL
    if target != mf[o + _U1]:
        r = ramp_load(mf[o], mf[o + _U1], mf[o + _U2], mf[o + _U3], mf[o + _U4], mf[o + _U5],
                      target, tramp, fs, g[G_MINACC])
        mf[o], mf[o + _U1], mf[o + _U2], mf[o + _U3], mf[o + _U4], mf[o + _U5] = r
        rt |= 0x20000000
    if mf[o + _U5] == 0.0:
        rt &= ~0x20000000
        ov = mf[o]
    else:
        ov, mf[o + _U2], mf[o + _U5] = ramp_update(mf[o], mf[o + _U1], mf[o + _U2], mf[o + _U3],
                                                   mf[o + _U4], mf[o + _U5])
        mf[o] = ov
    v += ov

    rt_sh = rt >> 1
    fm0 = um * _U_NFM
    for i in range(NFM):
        fmk = fm0 + np.uint64(i)
        k = fmk * _U_NFI
        nsos = fmi[k + _U_FI_NSOS]
        if nsos == 0:
            continue
        bit = 0x10 << (2 * i)
        sw = (req & bit) != 0
        sw_out = (rt_sh & bit) != 0
        stype = fmi[k + _U_FI_STYPE]
        c0 = fmk * _U_NCOEF
        h0 = fmk * _U_NHIST
        # the input switch as one integer flag: LLVM then puts two selects on
        # the v -> filt path, not the chain of four the or-expression gives
        off = np.int64(stype >= 20) & ~(np.int64(sw_out) | (np.int64(stype == 22) & np.int64(sw)))
        filt = (0.0 if off else v) * coef[c0]
        c = c0 + _U1
        h = h0
        ns = np.uint64(nsos)
        if form == 0:
            for _ in range(ns):
                w = hist[h]
                u = hist[h + _U1]
                new_w = filt + coef[c] * w + coef[c + _U1] * u
                filt = filt + w * coef[c + _U2] + u * coef[c + _U3]
                hist[h] = new_w
                hist[h + _U1] = w + u
                c += _U4
                h += _U2
        else:
            for _ in range(ns):
                h1 = hist[h]
                h2 = hist[h + _U1]
                filt = filt - h1 * coef[c]
                new_w = filt - h2 * coef[c + _U1]
                filt = new_w + h1 * coef[c + _U2]
                filt = filt + h2 * coef[c + _U3]
                hist[h + _U1] = h1
                hist[h] = new_w
                c += _U4
                h += _U2
        if sw == sw_out:
            if sw:
                v = filt
            continue
        # a switch request in progress
        otype = stype % 10
        if otype == 1:
            sw_out = sw
            if sw_out:
                v = filt
        elif otype == 2:
            ramp = fmi[k + _U_FI_RAMP]
            kk = fmi[k + _U_FI_CNT]
            if kk == ramp:
                sw_out = sw
                if sw_out:
                    v = filt
                kk = 0
            else:
                if kk:
                    t = kk / ramp
                    if sw:
                        v = (1.0 - t) * v + t * filt
                    else:
                        v = t * v + (1.0 - t) * filt
                elif not sw:
                    v = filt
                kk += 1
            fmi[k + _U_FI_CNT] = kk
        else:
            ramp = fmi[k + _U_FI_RAMP]
            kk = fmi[k + _U_FI_CNT] + 1
            if otype == 3:
                compare = np.float32(v - filt)
            elif sw_out:
                compare = np.float32(filt)
            else:
                compare = np.float32(v)
            if compare < 0:
                compare = -compare
            if kk >= fmi[k + _U_FI_TIMEOUT] or compare <= np.float32(ramp):
                sw_out = sw
                if sw_out:
                    v = filt
                kk = 0
            elif sw_out:
                v = filt
            fmi[k + _U_FI_CNT] = kk
        if sw == sw_out:
            if not sw:
                for j in range(_U_NHIST):
                    hist[h0 + j] = 0.0
            if sw_out:
                rt |= 0x20 << (2 * i)
            else:
                rt &= ~(0x20 << (2 * i))
        rt_sh = rt >> 1

    gain = mf[fb + _U_MF_GAIN]
    o = fb + _U_MF_G_VAL
    if gain != mf[o + _U1]:
        r = ramp_load(mf[o], mf[o + _U1], mf[o + _U2], mf[o + _U3], mf[o + _U4], mf[o + _U5],
                      gain, tramp, fs, g[G_MINACC])
        mf[o], mf[o + _U1], mf[o + _U2], mf[o + _U3], mf[o + _U4], mf[o + _U5] = r
        rt |= 0x10000000
    if mf[o + _U5] == 0.0:
        rt &= ~0x10000000
        gv = mf[o]
    else:
        gv, mf[o + _U2], mf[o + _U5] = ramp_update(mf[o], mf[o + _U1], mf[o + _U2], mf[o + _U3],
                                                   mf[o + _U4], mf[o + _U5])
        mf[o] = gv
    out = v * gv
    if out > 1e20:
        out = 1e20
    if req & 0x1000000:
        lim = mf[fb + _U_MF_LIMIT]
        if out > lim:
            out = lim
        elif out < -lim:
            out = -lim
    mf[fb + _U_MF_OUT] = out

    if req & 0x8000000:
        out = mf[fb + _U_MF_OUTPUT]
    elif req & 0x4000000:
        mf[fb + _U_MF_OUTPUT] = out
        if req & 0x2000000:
            d = fb + _U_MF_DEC0
            y = out * g[G_DEC]
            for k in range(2):  # the RCG's two decimation biquads
                s = d + _U2 * np.uint64(k)
                c = G_DEC + 1 + 4 * k
                h1 = mf[s]
                h2 = mf[s + _U1]
                y = y - h1 * g[c]
                new_w = y - h2 * g[c + 1]
                y = new_w + h1 * g[c + 2]
                y = y + h2 * g[c + 3]
                mf[s + _U1] = h1
                mf[s] = new_w
            mf[fb + _U_MF_OUT16] = np.float64(np.float32(y))
        else:
            mf[fb + _U_MF_OUT16] = out
    else:
        mf[fb + _U_MF_OUTPUT] = 0.0
        mf[fb + _U_MF_OUT16] = 0.0
        out = 0.0
    mi[mb + _U_MI_RT] = rt
    # A last use of g at the single exit (fs is finite): numba then drops the
    # reference counting of the state arrays instead of paying it every call.
    mf[fb + _U_MF_OUT] += 0.0 * g[G_FS]
    return out


@njit(cache=True, error_model="numpy")
def run_block(state, m, x, exc, out):
    """Run module ``m`` over a block: ``out[k] = fm_step(state, m, x[k], exc[k])``.

    Parameters
    ----------
    state : tuple of numpy.ndarray
    m : int
    x, exc, out : numpy.ndarray of float64, same length
    """
    for k in range(x.shape[0]):
        out[k] = fm_step(state, m, x[k], exc[k])


@njit(cache=True, error_model="numpy")
def run_bank(state, x, exc, out):
    """Run every module of a bank over a block, module ``m`` on row ``m``.

    Parameters
    ----------
    state : tuple of numpy.ndarray
    x, exc, out : numpy.ndarray of float64, shape (n_modules, n_samples)
    """
    for m in range(x.shape[0]):
        for k in range(x.shape[1]):
            out[m, k] = fm_step(state, m, x[m, k], exc[m, k])


def _f32(v: float) -> float:
    return float(np.float32(v))


class ModuleBank:
    """The state of ``n_modules`` standard filter modules, for the compiled kernel.

    Parameters
    ----------
    n_modules : int
        Number of module slots.
    fs : float
        Model rate in Hz (sets the ramp rates and the decimation filter).
    form : {"biquad", "df2"}
        Realisation of the sections; the RCG's default is the biquad form.

    Notes
    -----
    Every slot starts as the RCG starts a module: no filters, GAIN 1,
    OFFSET 0, TRAMP 0, LIMIT 0, INPUT, OUTPUT and DECIMATION on. ``state`` is
    the tuple the kernel functions take; its arrays are the bank's own (no
    copy), so writes between blocks are seen by the next block.
    """

    def __init__(self, n_modules: int, fs: float, form: str = "biquad"):
        if n_modules < 1:
            raise ValueError(f"n_modules = {n_modules}: expected at least 1")
        if not fs > 0:
            raise ValueError(f"fs = {fs}: expected a positive rate in Hz")
        self.n = int(n_modules)
        self.fs = float(fs)
        self.form = form
        self._form = form_code(form)
        n = self.n
        self.coef = np.zeros(n * NFM * NCOEF)
        self.hist = np.zeros(n * NFM * NHIST)
        self.fmi = np.zeros(n * NFM * NFI, dtype=np.int64)
        self.mi = np.zeros(n * NMI, dtype=np.int64)
        self.mf = np.zeros(n * NMF)
        self.g = np.zeros(NG)
        self.g[G_FS] = self.fs
        self.g[G_MINACC] = 0.05 * self.fs
        self.g[G_DEC:G_DEC + 9] = decimation_coefficients(self.fs)
        self.state = (self.coef, self.hist, self.fmi, self.mi, self.mf, self.g)
        self.names = [""] * n
        self.labels = [[""] * NFM for _ in range(n)]
        self.modules = [None] * n
        self._staged = [None] * n
        self._settings = [dict() for _ in range(n)]
        self._swreq = [0] * n
        self._swmask = [0] * n
        for m in range(n):
            self._startup(m)

    # -- loading --------------------------------------------------------
    def _startup(self, m):
        self.mi[m * NMI + MI_REQ] = R.STARTUP_REQUEST
        self.mi[m * NMI + MI_RT] = 0
        self.mi[m * NMI + MI_FORM] = self._form
        fb = m * NMF
        self.mf[fb:fb + NMF] = 0.0
        self.mf[fb + MF_GAIN] = 1.0
        self.mf[fb + MF_G_VAL] = 1.0
        self.mf[fb + MF_G_REQ] = 1.0
        self._settings[m] = {"GAIN": 1.0, "OFFSET": 0.0, "TRAMP": 0.0, "LIMIT": 0.0}
        self._swreq[m] = 0
        self._swmask[m] = 0

    def _check_slot(self, m):
        if not (0 <= m < self.n):
            raise IndexError(f"module slot {m}: expected 0..{self.n - 1}")

    def _fm_arrays(self, module, name):
        """Validated per-FM arrays of a foton Module (nothing written yet)."""
        nsos = np.zeros(NFM, dtype=np.int64)
        ints = np.zeros((NFM, 3), dtype=np.int64)
        coefs = np.zeros((NFM, NCOEF))
        labels = [""] * NFM
        if module is None:
            return nsos, ints, coefs, labels
        for idx, sec in module.sections.items():
            where = f"module {name} FM{idx + 1}"
            if not 0 <= idx < NFM:
                raise ValueError(f"{where}: section index {idx}, expected 0..9")
            c = np.asarray(sec.coefs, dtype=float).reshape(-1, 4)
            if len(c) > MAX_SOS:
                raise ValueError(f"{where}: {len(c)} second-order sections, expected at most {MAX_SOS}")
            if sec.input_type not in (1, 2) or not 1 <= sec.output_type <= 4:
                raise ValueError(
                    f"{where}: switching type {sec.switching}, expected 10*input + output "
                    "with input 1 or 2 and output 1..4"
                )
            if not np.all(np.isfinite(c)) or not np.isfinite(sec.gain):
                raise ValueError(f"{where}: coefficients are not all finite")
            rows = online_to_biquad(c) if self._form == BIQUAD else c
            nsos[idx] = len(c)
            ints[idx] = (sec.switching, int(sec.ramp), int(sec.timeout))
            coefs[idx, 0] = sec.gain
            coefs[idx, 1:1 + 4 * len(c)] = rows.ravel()
            labels[idx] = sec.name
        return nsos, ints, coefs, labels

    def load(self, m: int, module, name: str | None = None) -> None:
        """Load a foton Module into slot ``m`` and start it as the RCG starts a module.

        Parameters
        ----------
        m : int
            Slot.
        module : filters.foton.Module or None
            Its sections become FM1..FM10; None leaves every FM empty.
        name : str, optional
            The module's name (defaults to ``module.name``).

        Raises
        ------
        ValueError
            A section with more than ten SOS, a switching type the RCG
            refuses, or non-finite coefficients; the slot is left unchanged.
        """
        self._check_slot(m)
        name = name if name is not None else (module.name if module is not None else "")
        nsos, ints, coefs, labels = self._fm_arrays(module, name)
        self._startup(m)
        base = m * NFM
        self.coef[base * NCOEF:(base + NFM) * NCOEF] = coefs.ravel()
        self.hist[base * NHIST:(base + NFM) * NHIST] = 0.0
        fmi = self.fmi[base * NFI:(base + NFM) * NFI].reshape(NFM, NFI)
        fmi[:] = 0
        fmi[:, FI_NSOS] = nsos
        fmi[:, FI_STYPE:FI_TIMEOUT + 1] = ints
        self.names[m] = name
        self.modules[m] = module
        self.labels[m] = labels
        self._staged[m] = None

    def load_biquad(self, m: int, index: int, cascade, name: str = "", switching: int = 11,
                    ramp: int = 0, timeout: int = 0) -> None:
        """Put a cascade given in biquad form straight into FM ``index + 1`` of slot ``m``.

        A foton file can only carry online rows, which near z = 1 lose digits
        the biquad form keeps (see `filters.blend`); this takes the biquad
        rows as they are. The FM's history is cleared; the rest of the module
        is untouched.

        Parameters
        ----------
        m : int
            Slot.
        index : int
            0..9 (FM1 is 0).
        cascade : filters.blend.BiquadCascade
            ``gain`` and rows ``bq`` (``a11 a12 c1 c2``).
        name : str
            The FM's label.
        switching, ramp, timeout : int
            As in a foton declaration.

        Raises
        ------
        ValueError
            The bank runs direct form II, or the cascade or switching type is invalid.
        """
        self._check_slot(m)
        if self._form != BIQUAD:
            raise ValueError("load_biquad: this bank runs direct form II; biquad rows need form='biquad'")
        if not 0 <= index < NFM:
            raise ValueError(f"FM index {index}: expected 0..9")
        bq = np.asarray(cascade.bq, dtype=float).reshape(-1, 4)
        if len(bq) > MAX_SOS or not np.all(np.isfinite(bq)) or not np.isfinite(cascade.gain):
            raise ValueError(f"module {self.names[m]} FM{index + 1}: expected at most 10 finite sections")
        if switching // 10 not in (1, 2) or not 1 <= switching % 10 <= 4:
            raise ValueError(f"module {self.names[m]} FM{index + 1}: switching type {switching}, "
                             "expected 10*input + output with input 1 or 2 and output 1..4")
        k = m * NFM + index
        self.coef[k * NCOEF:(k + 1) * NCOEF] = 0.0
        self.coef[k * NCOEF] = cascade.gain
        self.coef[k * NCOEF + 1:k * NCOEF + 1 + 4 * len(bq)] = bq.ravel()
        self.hist[k * NHIST:(k + 1) * NHIST] = 0.0
        self.fmi[k * NFI:(k + 1) * NFI] = (len(bq), switching, ramp, timeout, 0)
        self.labels[m][index] = name

    def stage(self, m: int, module) -> None:
        """Offer new coefficients for slot ``m``, taken in by a write of RSET = 1.

        Parameters
        ----------
        m : int
        module : filters.foton.Module or None
            As for `load`; validated now.
        """
        self._check_slot(m)
        self._fm_arrays(module, self.names[m])
        self._staged[m] = (module,)

    def _reload(self, m):
        """RSET 1, as readCoefVme2: clear only the FMs whose coefficients changed."""
        module = self._staged[m][0] if self._staged[m] is not None else self.modules[m]
        nsos, ints, coefs, labels = self._fm_arrays(module, self.names[m])
        base = m * NFM
        coef = self.coef[base * NCOEF:(base + NFM) * NCOEF].reshape(NFM, NCOEF)
        hist = self.hist[base * NHIST:(base + NFM) * NHIST].reshape(NFM, NHIST)
        fmi = self.fmi[base * NFI:(base + NFM) * NFI].reshape(NFM, NFI)
        rt = int(self.mi[m * NMI + MI_RT])
        for i in range(NFM):
            if nsos[i] == 0:
                rt &= ~R.FM_ENGAGED[i]
                fmi[i, FI_NSOS] = 0
                continue
            used = 1 + 4 * int(nsos[i])
            if np.any(coef[i, :used] != coefs[i, :used]):
                hist[i] = 0.0
            coef[i, :used] = coefs[i, :used]
            fmi[i, FI_NSOS] = nsos[i]
            fmi[i, FI_STYPE:FI_TIMEOUT + 1] = ints[i]
        self.mi[m * NMI + MI_RT] = rt
        self.modules[m] = module
        self.labels[m] = labels
        self._staged[m] = None

    def clear_history(self, m: int) -> None:
        """RSET 2: clear every section history of slot ``m`` and the decimation history."""
        self._check_slot(m)
        base = m * NFM
        self.hist[base * NHIST:(base + NFM) * NHIST] = 0.0
        self.mf[m * NMF + MF_DEC0:m * NMF + MF_DEC3 + 1] = 0.0

    # -- records --------------------------------------------------------
    def records(self) -> dict:
        """Describe each record suffix: ``{suffix: filters.records.Record}``."""
        return dict(R.RECORDS)

    def write(self, m: int, record: str, value) -> None:
        """Write a record of module ``m`` between blocks, as an EPICS put would.

        Parameters
        ----------
        m : int
            Slot.
        record : str
            Suffix: GAIN OFFSET TRAMP LIMIT SW1 SW2 SW1S SW2S RSET SWREQ SWMASK.
        value : int or float

        Raises
        ------
        filters.module.RecordError
            Read-only or unknown record, wrong type, NaN, out of range;
            nothing is changed.
        """
        self._check_slot(m)
        v = R.validate(record, value)
        fb = m * NMF
        mb = m * NMI
        req = int(self.mi[mb + MI_REQ])
        if record in ("GAIN", "OFFSET", "TRAMP", "LIMIT"):
            self._settings[m][record] = float(v)
            slot = {"GAIN": MF_GAIN, "OFFSET": MF_OFFSET, "TRAMP": MF_TRAMP, "LIMIT": MF_LIMIT}[record]
            self.mf[fb + slot] = _f32(v)
        elif record == "SW1":
            if v:
                self.mi[mb + MI_REQ] = req ^ v
        elif record == "SW2":
            if v:
                self.mi[mb + MI_REQ] = req ^ (v << 16)
        elif record == "SW1S":
            self.mi[mb + MI_REQ] = (req & 0xFFFF0000) | v
        elif record == "SW2S":
            self.mi[mb + MI_REQ] = (req & 0xFFFF) | (v << 16)
        elif record == "SWREQ":
            self._swreq[m] = v
        elif record == "SWMASK":
            self._swmask[m] = v
        elif record == "RSET":
            if v & 2:
                self.clear_history(m)
            if v & 1:
                self._reload(m)

    def read(self, m: int, record: str):
        """Read a record or test point of module ``m`` (last value of the last block).

        Parameters
        ----------
        m : int
        record : str
            Any suffix of `records` or a test point IN1 IN2 EXC OUT.

        Returns
        -------
        float, int or str
        """
        self._check_slot(m)
        fb = m * NMF
        req = int(self.mi[m * NMI + MI_REQ])
        rt = int(self.mi[m * NMI + MI_RT])
        simple = {"INMON": MF_IN1, "IN1": MF_IN1, "EXCMON": MF_EXC, "EXC": MF_EXC, "IN2": MF_IN2,
                  "OUTMON": MF_OUT, "OUT": MF_OUT, "OUTPUT": MF_OUTPUT, "OUT16": MF_OUT16}
        if record in simple:
            return float(self.mf[fb + simple[record]])
        if record in ("GAIN", "OFFSET", "TRAMP", "LIMIT"):
            return self._settings[m][record]
        if record in ("SW1", "SW2", "RSET"):
            return 0
        if record == "SW1S":
            return req & 0xFFFF
        if record == "SW2S":
            return (req >> 16) & 0xFFFF
        if record == "SW1R":
            return (req & R.SW1R_REQUEST_MASK) | (rt & R.SW1R_RT_MASK)
        if record == "SW2R":
            return ((req >> 16) & R.SW2R_REQUEST_MASK) | ((rt >> 16) & R.SW2R_RT_MASK)
        if record == "SWSTAT":
            return self.swstat(m)
        if record == "SWSTR":
            return R.swstr(self.swstat(m))
        if record == "SWREQ":
            return self._swreq[m]
        if record == "SWMASK":
            return self._swmask[m]
        if record.startswith("Name") and record in R.RECORDS:
            return self.labels[m][int(record[4:])]
        raise RecordError(f"unknown record {record!r}: expected one of {', '.join(R.RECORDS)} or a test point")

    def readbacks(self) -> dict[str, np.ndarray]:
        """Every module's monitor and switch readbacks at once, for the 16 Hz publication.

        Returns
        -------
        dict of str to numpy.ndarray
            ``INMON EXCMON OUTMON OUTPUT OUT16`` (float64) and ``SW1S SW2S
            SW1R SW2R SWSTAT`` (int64), one entry per slot; the same values
            `read` gives one at a time.
        """
        mf = self.mf.reshape(self.n, NMF)
        req = self.mi[MI_REQ::NMI]
        rt = self.mi[MI_RT::NMI]
        # SWSTAT bit i is request bit SWSTAT_SOURCE[i]: one pass over all of them (the
        # readbacks run 16 times a second beside the cycle thread: few NumPy calls)
        stat = ((req[:, None] & _SWSTAT_SOURCE) != 0).astype(np.int64) @ _SWSTAT_WEIGHTS
        stat |= np.where(rt & R.GAIN_RAMPING, R.SWSTAT_GAIN_RAMPING, 0)
        stat |= np.where(rt & R.OFFSET_RAMPING, R.SWSTAT_OFFSET_RAMPING, 0)
        mask = np.asarray(self._swmask, dtype=np.int64)
        differs = (stat & mask) != (np.asarray(self._swreq, dtype=np.int64) & mask)
        stat |= np.where(differs, R.SWSTAT_DIFFERS, 0)
        return {
            "INMON": mf[:, MF_IN1].copy(),
            "EXCMON": mf[:, MF_EXC].copy(),
            "OUTMON": mf[:, MF_OUT].copy(),
            "OUTPUT": mf[:, MF_OUTPUT].copy(),
            "OUT16": mf[:, MF_OUT16].copy(),
            "SW1S": req & 0xFFFF,
            "SW2S": (req >> 16) & 0xFFFF,
            "SW1R": (req & R.SW1R_REQUEST_MASK) | (rt & R.SW1R_RT_MASK),
            "SW2R": ((req >> 16) & R.SW2R_REQUEST_MASK) | ((rt >> 16) & R.SW2R_RT_MASK),
            "SWSTAT": stat,
        }

    def setting_readbacks(self, slots) -> dict[str, list]:
        """``GAIN OFFSET TRAMP LIMIT SWREQ SWMASK`` of the modules ``slots`` at once.

        The values `read` gives one at a time, as lists in the order of
        ``slots``: a thousand `read` calls would hold the interpreter for
        half a millisecond.
        """
        out = {k: [self._settings[m][k] for m in slots] for k in ("GAIN", "OFFSET", "TRAMP", "LIMIT")}
        out["SWREQ"] = [self._swreq[m] for m in slots]
        out["SWMASK"] = [self._swmask[m] for m in slots]
        return out

    def swstat(self, m: int) -> int:
        """SWSTAT of module ``m``: settings bits, ramping flags, SWREQ mismatch flag."""
        req = int(self.mi[m * NMI + MI_REQ])
        rt = int(self.mi[m * NMI + MI_RT])
        val = R.swstat_settings(req)
        if rt & R.GAIN_RAMPING:
            val |= R.SWSTAT_GAIN_RAMPING
        if rt & R.OFFSET_RAMPING:
            val |= R.SWSTAT_OFFSET_RAMPING
        mask = self._swmask[m]
        if (val & mask) != (self._swreq[m] & mask):
            val |= R.SWSTAT_DIFFERS
        return val

    def nsos(self, m: int, fm: int) -> int:
        """Number of second-order sections FM ``fm`` (0..9) of module ``m`` holds now."""
        self._check_slot(m)
        return int(self.fmi[(m * NFM + fm) * NFI + FI_NSOS])

    def history(self, m: int, fm: int) -> np.ndarray:
        """A copy of the section states of FM ``fm`` (0..9) of module ``m``, shape (nsos, 2)."""
        self._check_slot(m)
        k = (m * NFM + fm)
        nsos = int(self.fmi[k * NFI + FI_NSOS])
        return self.hist[k * NHIST:k * NHIST + 2 * nsos].reshape(nsos, 2).copy()

    def decimation_history(self, m: int) -> np.ndarray:
        """A copy of the decimation filter's four states of module ``m``."""
        return self.mf[m * NMF + MF_DEC0:m * NMF + MF_DEC3 + 1].copy()

    def response(self, m: int, f, engaged=None, gain=None, source: str = "IN1") -> np.ndarray:
        """Frequency response of module ``m``; see `filters.response.bank_response`."""
        from filters.response import bank_response

        self._check_slot(m)
        return bank_response(self, m, f, engaged, gain, source)

    def engaged(self, m: int) -> list[int]:
        """Indices (0..9) of the FMs of module ``m`` whose output is engaged now."""
        rt = int(self.mi[m * NMI + MI_RT])
        return [i for i in range(NFM) if rt & R.FM_ENGAGED[i]]

    def gain(self, m: int) -> float:
        """The gain module ``m`` applies this cycle (its ramp's present value)."""
        return float(self.mf[m * NMF + MF_G_VAL])

    def slot(self, name: str) -> int:
        """The slot of the module loaded under ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no module named {name!r} in this bank") from None
