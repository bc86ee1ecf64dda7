"""bench/runner.py runs and reports every figure it promises (no timing is asserted)."""

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench" / "runner.py"


def bench_module():
    """bench/runner.py as a module."""
    spec = importlib.util.spec_from_file_location("bench_runner", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_bench_prints_one_json_object():
    out = subprocess.run([sys.executable, str(BENCH), "--json", "--seconds", "0.05",
                          "--repeat", "1", "--cycles", "64", "--block-seconds", "0.1"],
                         check=True, capture_output=True, text=True, timeout=600).stdout
    res = json.loads(out)
    assert set(res["per_block"]) == {"gemini_p1_2048Hz_block2", "gemini_p1_16384Hz_block16"}
    for v in res["per_block"].values():
        assert v["blocks_per_s"] == 1024
        assert set(v["parts_us"]) == set(bench_module().PARTS)
        assert all(u >= 0 for u in v["parts_us"].values()) and v["step_cpu_us"] > 0
        assert v["cpu_fraction_at_rate"] == pytest.approx(v["step_cpu_us"] * 1e-6 * 1024)
    assert set(res["kernel"]) == {f"bank{n}_block{b}" for n in (50, 200, 800) for b in (1, 8, 64)}
    for v in res["kernel"].values():
        assert v["kernel_us_per_cycle"] > 0 and v["c_us_per_cycle"] > 0
        assert v["ratio_to_c"] == v["kernel_us_per_cycle"] / v["c_us_per_cycle"]
        # called from Python once per block: numba through KernelArgs, C through ctypes
        assert v["from_python_us_per_cycle"] > 0 and v["c_from_python_us_per_cycle"] > 0
        assert v["from_python_ratio_to_c"] == (v["from_python_us_per_cycle"]
                                               / v["c_from_python_us_per_cycle"])
        assert v["unpacked_ratio_to_c"] == (v["unpacked_us_per_cycle"]
                                            / v["c_from_python_us_per_cycle"])
        assert v["outputs_agree"] <= 1e-12
    assert {"platform_block1", "platform_block8", "platform_block64"} <= set(res["platform"])
    for key in ("paced_4096Hz_block4", "paced_16384Hz_block16"):
        for who in ("runner", "c_loop"):
            assert {"overrun_rate", "p50_us", "p99_us", "max_us"} <= set(res["paced"][key][who])


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_output_check_sees_a_model_that_differs_from_the_c_reference(tmp_path):
    """The agreement check is not vacuous: three engaged sections against C's four differ."""
    bench = bench_module()
    exe = bench.build_c(tmp_path)
    r = bench.make_runner(bench.synthetic_model(tmp_path, 50, 16))
    try:
        bench.engage(r)
        assert bench.check_outputs(exe, r, 50) == 0.0
        bench.engage(r, press=0x400)  # FM4 off: three sections left
        assert bench.check_outputs(exe, r, 50) > 1e-3
    finally:
        r.close()
