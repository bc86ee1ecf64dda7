"""The compiled kernel: the bank's layout, start-up state, and use from another njit function."""

import re

import numpy as np
import pytest
import scipy.signal as sig
from numba import njit

from filters.foton import Module, Section
from filters.kernel import ModuleBank, fm_step, run_bank, run_block
from filters.module import RecordError
from filters.sos import sos_to_online


def _section(index, sos, switching=11, ramp=0, timeout=0, name=None):
    gain, coefs = sos_to_online(sos)
    return Section(index, name or f"F{index + 1}", switching, ramp, timeout, gain, coefs)


def _module(name="TEST"):
    lp = sig.butter(4, 20, fs=2048, output="sos")
    hp = sig.butter(2, 1, btype="high", fs=2048, output="sos")
    return Module(name, {0: _section(0, lp, name="LP20"), 2: _section(2, hp, name="HP1")})


@njit(cache=True)
def _runner_cycle(state, nmod, x, out):
    """What a runner's cycle kernel does: every module, every sample, state passed through."""
    for k in range(x.shape[1]):
        for m in range(nmod):
            out[m, k] = fm_step(state, m, x[m, k], 0.0)


def test_fm_step_runs_inside_another_njit_function():
    bank = ModuleBank(3, 2048)
    for m in range(3):
        bank.load(m, _module(f"M{m}"))
    bank.write(1, "SW1", 0x10)  # FM1 on in module 1
    bank.write(2, "GAIN", -3.0)
    x = np.random.default_rng(0).standard_normal((3, 500))
    out = np.empty_like(x)
    _runner_cycle(bank.state, 3, x, out)
    np.testing.assert_array_equal(out[0], x[0])
    lp = sig.butter(4, 20, fs=2048, output="sos")
    np.testing.assert_allclose(out[1], sig.sosfilt(lp, x[1]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[2], -3.0 * x[2], rtol=0, atol=0)


def test_run_bank_and_run_block_agree_with_fm_step_per_sample():
    a, b = ModuleBank(2, 4096), ModuleBank(2, 4096)
    for bank in (a, b):
        for m in range(2):
            bank.load(m, _module())
            bank.write(m, "SW1", 0x50)  # FM1 and FM3
    x = np.random.default_rng(1).standard_normal((2, 300))
    e = np.random.default_rng(2).standard_normal((2, 300))
    out_a = np.empty_like(x)
    run_bank(a.state, x, e, out_a)
    for m in range(2):
        out_b = np.empty(300)
        run_block(b.state, m, x[m], e[m], out_b)
        np.testing.assert_array_equal(out_a[m], out_b)


def test_startup_state_is_the_rcg_default():
    bank = ModuleBank(2, 16384)
    bank.load(0, _module())
    for m in range(2):
        assert bank.read(m, "GAIN") == 1.0
        assert bank.read(m, "OFFSET") == 0.0
        assert bank.read(m, "TRAMP") == 0.0
        assert bank.read(m, "LIMIT") == 0.0
        assert bank.read(m, "SW1S") == 0x4
        assert bank.read(m, "SW2S") == 0x600
        assert bank.read(m, "SWSTR") == "IN,OT,DC"
    assert bank.read(0, "Name00") == "LP20"
    assert bank.read(0, "Name02") == "HP1"
    assert bank.read(0, "Name01") == ""


def test_load_refuses_what_the_rcg_refuses_and_keeps_the_slot():
    bank = ModuleBank(1, 2048)
    bank.load(0, _module())
    bank.write(0, "GAIN", 5.0)
    bad = _module()
    bad.sections[1] = _section(1, sig.butter(2, 5, fs=2048, output="sos"), switching=15)
    with pytest.raises(ValueError, match="FM2: switching type 15"):
        bank.load(0, bad)
    too_long = Module("X", {0: _section(0, sig.butter(22, 5, fs=2048, output="sos"))})
    with pytest.raises(ValueError, match="11 second-order sections, expected at most 10"):
        bank.load(0, too_long)
    assert bank.read(0, "GAIN") == 5.0


def test_bank_rejects_bad_slot_and_form():
    with pytest.raises(ValueError, match="expected one of"):
        ModuleBank(1, 2048, form="df1")
    bank = ModuleBank(1, 2048)
    with pytest.raises(IndexError, match="expected 0..0"):
        bank.read(1, "GAIN")
    with pytest.raises(RecordError):
        bank.read(0, "NOPE")


def test_load_biquad_refuses_df2_banks_and_bad_switching():
    from filters.blend import BiquadCascade

    cascade = BiquadCascade.from_sos(sig.butter(2, 5, fs=2048, output="sos"))
    with pytest.raises(ValueError, match="direct form II"):
        ModuleBank(1, 2048, form="df2").load_biquad(0, 0, cascade)
    bank = ModuleBank(1, 2048)
    with pytest.raises(ValueError, match="switching type 31"):
        bank.load_biquad(0, 0, cascade, switching=31)
    with pytest.raises(ValueError, match="expected 0..9"):
        bank.load_biquad(0, 10, cascade)
    bank.load_biquad(0, 4, cascade, "LP5")
    assert bank.nsos(0, 4) == 1 and bank.read(0, "Name04") == "LP5"


def test_records_describe_every_suffix():
    recs = ModuleBank(1, 2048).records()
    for sfx in ("GAIN", "OFFSET", "TRAMP", "LIMIT", "SW1", "SW2", "SW1S", "SW2S", "RSET", "SWREQ", "SWMASK"):
        assert not recs[sfx].readonly, sfx
    for sfx in ("INMON", "EXCMON", "OUTMON", "OUTPUT", "OUT16", "SW1R", "SW2R", "SWSTAT", "SWSTR",
                *(f"Name{i:02d}" for i in range(10))):
        assert recs[sfx].readonly, sfx
    assert recs["TRAMP"].units == "s"


def test_fm_step_neither_allocates_nor_reference_counts():
    """The per-sample path must stay free of NRT calls (each costs tens of ns).

    The cached dispatcher cannot be inspected, so the same source is compiled
    afresh with the same options and its LLVM IR read.
    """
    fresh = njit(error_model="numpy")(fm_step.py_func)
    bank = ModuleBank(1, 2048)
    bank.load(0, _module())
    fresh(bank.state, 0, 1.0, 0.0)
    ir = fresh.inspect_llvm(fresh.signatures[0])
    # the native function, not the CPython wrapper that unboxes the arguments
    body = []
    for f in ir.split("\ndefine ")[1:]:
        name = re.search(r"@([\w.$]+)\(", f).group(1)
        if "fm_step" in name and "cpython" not in name:
            body.append(f)
    assert body
    for f in body:
        for call in ("NRT_incref", "NRT_decref", "NRT_MemInfo_alloc", "numba_do_raise"):
            assert f"@{call}(" not in f, call


def test_readbacks_of_all_modules_equal_one_at_a_time_reads():
    bank = ModuleBank(4, 2048)
    for m in range(4):
        bank.load(m, _module())
    bank.write(0, "SW1", 0x10 | 0x8)
    bank.write(1, "SW2", 0x800 | 0x100)
    bank.write(2, "TRAMP", 1.0)
    bank.write(2, "GAIN", 5.0)
    bank.write(3, "SWMASK", 0x1FFFF)
    x = np.random.default_rng(3).standard_normal((4, 50))
    run_bank(bank.state, x, x * 0.5, np.empty_like(x))
    rb = bank.readbacks()
    for sfx, values in rb.items():
        for m in range(4):
            assert values[m] == bank.read(m, sfx), (sfx, m)
    assert rb["SWSTAT"][2] & 0x10000000 and rb["SWSTAT"][3] & 0x40000
    slots = [3, 0, 2]
    settings = bank.setting_readbacks(slots)
    assert set(settings) == {"GAIN", "OFFSET", "TRAMP", "LIMIT", "SWREQ", "SWMASK"}
    for sfx, values in settings.items():
        assert values == [bank.read(m, sfx) for m in slots], sfx
    assert settings["GAIN"][2] == 5.0 and settings["SWMASK"][0] == 0x1FFFF
