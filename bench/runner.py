"""The runner's speed: kernel cost per cycle against C, and paced timing against a C loop.

Kernel: models of 50, 200 and 800 standard filter modules (four engaged
sections each, one SOS per section, module outputs summed into DAC channels),
the GEMINI-shaped test model and, when present, the project's GEMINI models
(``models/gemini_p*_et.yaml``, FM1..FM4 pressed on every module), run
through :func:`rts.kernel.run_cycles` at block sizes 1, 8 and 64; the floor is ``bench/c/runner_ref.c``,
built with ``cc -O2`` in this run: the same modules run by the C
transcription of the kernel's module (``bench/c/filter_module.c``: switch
states, offset and gain ramps, sections in the RCG's biquad form, clamp,
LIMIT, HOLD, OUTPUT, OUT16 decimation, readback slots) on the same flat
arrays, EXC read from an array, outputs summed into DAC channels. Before
timing, both run the same model from rest on the same ADC values and their
DAC outputs are compared (``outputs_agree``, largest difference relative to
the largest output). Each kernel is timed called two ways: block after block
from a compiled loop (numba's from a numba loop, C's from its ``kernel``
command), which is the arithmetic alone; and from Python once per block (numba
through :class:`rts.kernel.KernelArgs` as the runner calls it, C through
ctypes from the library built of the same file), which adds what a call from
the runner's Python costs. Every figure is the best of ``--repeat``
interleaved trials, since other processes share the CPU. The whole runner step
(kernel plus the Python between blocks) is shown beside the kernel; the GEMINI
models' kernel figures are the from-Python ones.

Per block: GEMINI platform 1 at 2048 Hz x 2 and 16384 Hz x 16 (both 1024
blocks a second), recording its DAQ list through the daemon's recorder
process: CPU microseconds of each part of ``Runner.step`` (ADC ingest,
excitations, IPC, settings and kernel, overflows, DAC write, sinks,
diagnostics), the kernel alone, and the whole step as a fraction of a CPU.
``19-arg`` is the numba kernel called from Python with its nineteen
arrays, for the cost of numba's dispatch.

Paced: the GEMINI-shaped model on loopback cards, clocked by the runner's
own timer (virtual IOP) at 4096 Hz and 16384 Hz for ``--seconds`` each,
against a bare C pacing loop (same deadlines, same sleep-then-spin, no work)
measured in the same run: overrun rate and block-start lateness p50/p99/max.

    .venv/bin/python bench/runner.py [--seconds 60] [--repeat 5] [--block-seconds 5]
        [--only per_block|kernel|platform|paced] [--json]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import subprocess
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

import numba as nb
import numpy as np

from drivers.base import CardSpec
from drivers.loopback import LoopbackDriver
from filters import foton
from rts import kernel as K
from rts.compiler import compile_model, load_foton
from rts.model import load, loads
from rts.parts.ipc import IpcHub
from rts.runner import Runner
PLATFORM = HERE.parent / "tests" / "rts" / "data" / "platform.yaml"
#: the project's own GEMINI models, timed too when present
GEMINI = {"gemini_p1_et": HERE.parent / "models" / "gemini_p1_et.yaml",
          "gemini_p2_et": HERE.parent / "models" / "gemini_p2_et.yaml"}
SIZES = (50, 200, 800)
BLOCKS = (1, 8, 64)
NSEC = 4


def build_c(tmp: Path) -> Path:
    """Build runner_ref.c twice: the program, and the library beside it (``.so``)."""
    exe = tmp / "runner_ref"
    src = str(HERE / "c" / "runner_ref.c")
    subprocess.run(["cc", "-O2", "-o", str(exe), src, "-lm"], check=True)
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(exe.with_suffix(".so")), src, "-lm"],
                   check=True)
    return exe


def c_from_python_us(exe, nmod, nsec, cycles, block) -> float:
    """Microseconds per cycle of runner_ref.c's block called from Python through ctypes."""
    lib = ctypes.CDLL(str(exe.with_suffix(".so")))
    lib.runner_ref_setup(nmod, nsec, block)
    run = lib.runner_ref_block
    run.argtypes, run.restype = [], None
    run()
    calls = max(1, cycles // block)
    t = time.perf_counter()
    for _ in range(calls):
        run()
    return (time.perf_counter() - t) / (calls * block) * 1e6


@nb.njit
def _run_blocks(table, n, calls):
    for k in range(calls):
        K.run_packed(table, k * n, 0, n)


def c_kernel(exe, nmod, nsec, cycles, block) -> float:
    out = subprocess.run([str(exe), "kernel", str(nmod), str(nsec), str(cycles), str(block)],
                         check=True, capture_output=True, text=True).stdout
    return float(out) / 1000.0


def c_check(exe, nmod, cycles) -> np.ndarray:
    """DAC values of the C reference run from rest, shape (cycles, 16)."""
    out = subprocess.run([str(exe), "check", str(nmod), str(NSEC), str(cycles)],
                         check=True, capture_output=True, text=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.splitlines()])


def check_outputs(exe, r, nmod) -> float:
    """Run ``r``'s model from rest on runner_ref.c's ADC values; largest DAC difference to C.

    Returns
    -------
    float
        ``max |numba - C| / max |C|`` over every DAC value of one block.
    """
    bank, p, n = r.bank, r.program, r.n
    for m in range(bank.n):
        bank.clear_history(m)
    i = np.arange(n)[:, None]
    chans = np.array([ch for _, ch in p.adc_columns])[None, :]
    r._adc[:] = (37 * i + 101 * chans) % 2001 - 1000.0
    r._exc[:] = 0.0
    r.kernel_args.run(0, 0, n)
    ref = c_check(exe, nmod, n)
    ours = np.zeros_like(ref)
    for j, (_, ch) in enumerate(p.dac_columns):
        ours[:, ch] = r._dac[:, j]
    return float(np.max(np.abs(ours - ref)) / np.max(np.abs(ref)))


def synthetic_model(tmp: Path, nmod: int, block: int):
    """A model of ``nmod`` filter modules with the C reference's sections."""
    ff = foton.FotonFile(4096)
    for m in range(nmod):
        secs = {}
        for i in range(NSEC):
            secs[i] = foton.Section(i, f"s{i}", 11, 0, 0, 0.00125,
                                    np.array([[-1.9 + 0.001 * i, 0.905, 2.0, 1.0]]))
        ff.modules[f"F{m}"] = foton.Module(f"F{m}", secs)
    path = tmp / f"bank{nmod}.txt"
    foton.write(ff, path)
    parts = ["  ADC0: {type: adc, card: 0}"]
    parts += [f"  F{m}: {{type: filter, input: ADC0.{m % 32}}}" for m in range(nmod)]
    groups = [list(range(g, min(g + 50, nmod))) for g in range(0, nmod, 50)]
    for j, g in enumerate(groups):
        parts.append(f"  S{j}: {{type: sum, inputs: [{', '.join(f'F{m}' for m in g)}]}}")
    chans = ", ".join(f"{j % 16}: S{j}" for j in range(min(16, len(groups))))
    parts.append(f"  DAC0: {{type: dac, card: 0, channels: {{{chans}}}}}")
    text = (f"model: x1bench\nifo: X1\nsys: BNC\ndcuid: 99\nrate: 4096\nblock: {block}\n"
            f"foton: {path}\nadc: [{{card: 0, channels: 32}}]\ndac: [{{card: 0, channels: 16}}]\n"
            "parts:\n" + "\n".join(parts) + "\n")
    return loads(text, tmp / f"bank{nmod}.yaml")


def make_runner(model, clock="free", program=None):
    """The model on loopback cards fed with a fixed stretch of noise."""
    rng = np.random.default_rng(1)
    n = model.block * model.oversample
    adc = [CardSpec("adc", c.card, c.model, c.channels, c.bits, model.card_rate) for c in model.adc]
    dac = [CardSpec("dac", c.card, c.model, c.channels, c.bits, model.card_rate) for c in model.dac]
    noise = [rng.integers(-1000, 1000, (n * 64, c.channels)).astype(np.int32) for c in adc]

    def source(cycle, k):
        i = (cycle // k) % 64 * k
        return [x[i:i + k] for x in noise]

    r = Runner(model, LoopbackDriver(adc, dac, n, start_cycle=model.card_rate * 10**9,
                                     source=source), clock=clock, program=program, ipc=IpcHub())
    r.start()
    return r


def engage(r, press=0x10 | 0x40 | 0x100 | 0x400):
    for name in r.program.filters:
        r.put(f"{r.model.prefix}{name}_SW1", press)
    if f"{r.model.prefix}WD_RESET" in r.channels_table:
        r.put(f"{r.model.prefix}WD_RESET", 1)
    r.step()


def kernel_us(r, cycles, call="loop") -> float:
    """Microseconds per cycle of the kernel alone, run in the runner's own blocks.

    ``call``: ``"loop"``, block after block from a compiled loop, as
    runner_ref.c's ``kernel`` calls its block; ``"python"``, from Python
    per block as the runner calls it (:class:`rts.kernel.KernelArgs`, one
    argument table); ``"unpacked"``, from Python with the nineteen arrays
    of :func:`rts.kernel.run_cycles`, for the cost of numba's dispatch.
    """
    p = r.program
    n = r.n
    calls = max(1, cycles // n)
    if call == "loop":
        _run_blocks(r.kernel_args.table, n, 1)
        t = time.perf_counter()
        _run_blocks(r.kernel_args.table, n, calls)
        return (time.perf_counter() - t) / (calls * n) * 1e6
    if call == "python":
        run, table = K.run_packed, r.kernel_args.table     # as Runner._run_segments calls it
        run(table, 0, 0, n)
        t = time.perf_counter()
        for k in range(calls):
            run(table, k * n, 0, n)
        return (time.perf_counter() - t) / (calls * n) * 1e6
    args = (p.ops, p.ndelay, p.idx, r.par, r.ist, r.sig, r.bank.state)
    rest = (r._adc, r._exc, r._ipc_in, r._ipc_ok, r._ipc_out, r._dac, r._tp_src, r._tp)
    K.run_cycles(*args, 0, 0, n, r.rate, *rest)
    t = time.perf_counter()
    for k in range(calls):
        K.run_cycles(*args, k * n, 0, n, r.rate, *rest)
    return (time.perf_counter() - t) / (calls * n) * 1e6


def step_us(r, cycles) -> float:
    """Microseconds per cycle of the whole runner step (cards, kernel, Python between blocks)."""
    blocks = max(1, cycles // r.n)
    t = time.perf_counter()
    r.run(blocks=blocks)
    return (time.perf_counter() - t) / (blocks * r.n) * 1e6


def bench_kernels(exe, tmp, repeat, cycles):
    out = {}
    for nmod in SIZES:
        r = make_runner(synthetic_model(tmp, nmod, 64))
        engage(r)
        diff = check_outputs(exe, r, nmod)
        r.close()
        if not diff <= 1e-12:
            raise SystemExit(f"bench/runner.py: {nmod} modules, numba and C DAC outputs differ "
                             f"by {diff:.3g} of the largest; expected agreement to 1e-12")
        for block in BLOCKS:
            r = make_runner(synthetic_model(tmp, nmod, block))
            engage(r)
            cyc = max(64, cycles * 50 // nmod)
            loop, py, unpacked, c, c_py = [], [], [], [], []
            for _ in range(repeat):
                loop.append(kernel_us(r, cyc))
                py.append(kernel_us(r, cyc, "python"))
                unpacked.append(kernel_us(r, cyc, "unpacked"))
                c.append(c_kernel(exe, nmod, NSEC, cyc, block))
                c_py.append(c_from_python_us(exe, nmod, NSEC, cyc, block))
            st = step_us(r, cyc)
            out[f"bank{nmod}_block{block}"] = {
                "modules": nmod, "block": block, "kernel_us_per_cycle": min(loop),
                "c_us_per_cycle": min(c), "ratio_to_c": min(loop) / min(c),
                "from_python_us_per_cycle": min(py),
                "c_from_python_us_per_cycle": min(c_py),
                "from_python_ratio_to_c": min(py) / min(c_py),
                "unpacked_us_per_cycle": min(unpacked),
                "unpacked_ratio_to_c": min(unpacked) / min(c_py),
                "outputs_agree": diff,
                "step_us_per_cycle": st}
            r.close()
    return out


def bench_platform(repeat, cycles):
    """The GEMINI-shaped test model and the project's GEMINI models, per block size."""
    out = {}
    models = {"platform": PLATFORM, **{k: p for k, p in GEMINI.items() if p.is_file()}}
    for label, path in models.items():
        for block in BLOCKS:
            model = load(path)
            model.block = block
            r = make_runner(model)
            engage(r)
            k = min(kernel_us(r, cycles, "python") for _ in range(repeat))
            st = step_us(r, cycles)
            out[f"{label}_block{block}"] = {
                "block": block, "modules": len(r.program.filters),
                "kernel_us_per_cycle": k, "step_us_per_cycle": st,
                "kernel_fraction_of_16384Hz_period": k * 16384 / 1e6,
                "step_fraction_of_16384Hz_period": st * 16384 / 1e6}
            r.close()
    return out


#: The parts of one block, in :meth:`rts.runner.Runner._block`'s order (mirrored by `_timed_block`).
PARTS = ("read_adc", "adc_ingest", "excitations", "ipc_receive", "settings_kernel",
         "overflows", "dac_write", "ipc_send", "sinks", "diagnostics")


def _timed_block(r, times):
    """One block as ``Runner.step`` runs it, with the thread's CPU time read between its parts.

    Mirrors :meth:`rts.runner.Runner.step` and ``_block`` part for part (the
    runner itself carries no timers); ``times`` (len(PARTS),) accumulates
    CPU seconds per part. CPU time of this thread, not wall time: other
    processes taking the CPU meanwhile do not count, so the figures hold on
    a loaded machine.
    """
    pc = time.thread_time
    t0 = pc()
    blocks = r.driver.read_adc(1.0)
    t1 = pc()
    r._in_block = True
    r._deadline = None
    r._hold_check(t1)
    r._ingest_adc(blocks)
    c0, n = r.cycle, r.n
    t2 = pc()
    r._bind_excitations(c0)
    r._excite(c0, n)
    t3 = pc()
    r._ipc_receive(c0, n)
    t4 = pc()
    r._run_segments(c0, n)
    t5 = pc()
    r._account_adc_overflows()
    t6 = pc()
    r._write_dac(c0)
    t7 = pc()
    r._ipc_send(c0, n)
    t8 = pc()
    r._feed_sinks(c0, n)
    t9 = pc()
    r.cycle = c0 + n
    r._after_block(c0, n)
    r._in_block = False
    r.diag.block(n, pc() - t1, t1 - t0, False)
    t10 = pc()
    times += (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t7 - t6, t8 - t7, t9 - t8,
              t10 - t9)


def bench_per_block(tmp, seconds):
    """The Python around the kernel, per block, part by part: GEMINI platform 1.

    At the model's own rate and block (2048 Hz, 2 samples) and at 16384 Hz
    with 16: both 1024 blocks a second. The model records its DAQ list
    through a :class:`rts.daq.DaqRecorder` (the daemon's recorder, its ring
    large enough that the cycle never waits for it) and runs on loopback
    cards as fast as it can. ``parts_us`` are CPU microseconds per block
    (see `_timed_block`), ``kernel_us`` the kernel call alone and
    ``python_around_kernel_us`` the parts but ``read_adc`` (the loopback
    driver's) less the kernel; ``step_cpu_us`` is the whole ``Runner.step`` in CPU
    time of the cycle thread, ``step_us`` in wall time, both without the
    part timers; ``cpu_fraction_at_rate`` is ``step_cpu_us`` times the
    blocks per second.
    """
    from rts.daq import DaqRecorder

    out = {}
    path = GEMINI["gemini_p1_et"]
    if not path.is_file():
        return out
    for rate, block in ((2048, 2), (16384, 16)):
        model = load(path)
        if rate != model.rate:
            model.rate, model.card_rate, model.block = rate, rate, block
            program = compile_model(model, fotonfile=_rescaled_foton(load_foton(load(path)), rate))
        else:
            program = None
        r = make_runner(model, program=program)
        engage(r)
        rec = DaqRecorder(tmp / f"per_block_{rate}.mcap", r.daq_channels(), r.rate,
                          on_full="wait", buffer_seconds=3 * seconds + 2)
        try:
            r.add_daq_sink(rec)
            nblocks = int(seconds * rate / block)
            r.run(blocks=min(nblocks, 1024))     # warm up: compile, first allocations
            times = np.zeros(len(PARTS))
            for _ in range(nblocks):
                _timed_block(r, times)
            t, c = time.perf_counter(), time.thread_time()
            r.run(blocks=nblocks)
            step_cpu = (time.thread_time() - c) / nblocks * 1e6
            step = (time.perf_counter() - t) / nblocks * 1e6
            parts = dict(zip(PARTS, (times / nblocks * 1e6).tolist()))
            around = sum(v for k, v in parts.items() if k != "read_adc")
            run = r.kernel_args.run      # the kernel call alone, in CPU time too
            c = time.thread_time()
            for k in range(nblocks):
                run(k * block, 0, block)
            kernel = (time.thread_time() - c) / nblocks * 1e6
            out[f"gemini_p1_{rate}Hz_block{block}"] = {
                "rate": rate, "block": block, "blocks_per_s": rate / block,
                "parts_us": parts, "kernel_us": kernel,
                "python_around_kernel_us": around - kernel,
                "step_cpu_us": step_cpu, "step_us": step,
                "cpu_fraction_at_rate": step_cpu * 1e-6 * rate / block}
        finally:
            rec.close()
            r.close()
    return out


def _rescaled_foton(ff, rate):
    """The same foton file declared at another rate (the sections are only timed here)."""
    ff.rate = rate
    return ff


def percentiles(late_s):
    a = np.sort(np.asarray(late_s)) * 1e6
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a[-1])}


def bench_paced(exe, seconds):
    out = {}
    ff = load_foton(load(PLATFORM))
    for rate, block in ((4096, 4), (16384, 16)):
        model = load(PLATFORM)
        model.rate, model.card_rate, model.block = rate, rate, block
        program = compile_model(model, fotonfile=ff)
        r = make_runner(model, clock="timer", program=program)
        engage(r)
        blocks = int(seconds * rate / block)
        r.lateness.clear()
        r.diag.overruns = 0
        r.run(blocks=blocks, record_lateness=True)
        py = {"blocks": blocks, "overruns": r.diag.overruns,
              "overrun_rate": r.diag.overruns / blocks, **percentiles(r.lateness)}
        r.close()
        c_out = subprocess.run([str(exe), "pace", str(rate), str(block), str(seconds)],
                               check=True, capture_output=True, text=True).stdout.split()
        n, over, p50, p99, mx = int(c_out[0]), int(c_out[1]), *map(float, c_out[2:])
        c = {"blocks": n, "overruns": over, "overrun_rate": over / n,
             "p50_us": p50, "p99_us": p99, "max_us": mx}
        out[f"paced_{rate}Hz_block{block}"] = {
            "runner": py, "c_loop": c,
            "overrun_ratio_to_c": (py["overrun_rate"] / c["overrun_rate"]
                                   if c["overrun_rate"] else None)}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="paced run length per rate")
    p.add_argument("--repeat", type=int, default=5, help="interleaved trials per kernel figure")
    p.add_argument("--cycles", type=int, default=20000,
                   help="cycles per kernel trial for the 50-module model (scaled down for larger)")
    p.add_argument("--block-seconds", type=float, default=5.0,
                   help="model seconds of the per-block breakdown, per rate")
    p.add_argument("--only", choices=("per_block", "kernel", "platform", "paced"),
                   help="run one section")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        exe = build_c(tmp)
        want = lambda name: args.only in (None, name)  # noqa: E731
        res = {"per_block": bench_per_block(tmp, args.block_seconds) if want("per_block") else {},
               "kernel": bench_kernels(exe, tmp, args.repeat, args.cycles) if want("kernel") else {},
               "platform": bench_platform(args.repeat, args.cycles) if want("platform") else {},
               "paced": bench_paced(exe, args.seconds) if args.seconds > 0 and want("paced")
               else {}}
    if args.json:
        print(json.dumps(res))
        return 0
    for k, v in res["per_block"].items():
        print(f"{k}: one block, CPU us (mean of {int(args.block_seconds * v['blocks_per_s'])})")
        print("  " + "  ".join(f"{p} {u:.1f}" for p, u in v["parts_us"].items()))
        print(f"  kernel {v['kernel_us']:.1f}, Python around it {v['python_around_kernel_us']:.1f}; "
              f"whole step {v['step_cpu_us']:.1f} us CPU ({v['step_us']:.1f} wall): "
              f"{100 * v['cpu_fraction_at_rate']:.1f} % of a CPU at {v['blocks_per_s']:.0f} blocks/s")
    print("kernel, us per cycle (best of %d)" % args.repeat)
    print("  compiled loop: both kernels called block after block from compiled code;")
    print("  from Python: numba through KernelArgs, C through ctypes, once per block;")
    print("  19-arg: numba with run_cycles' nineteen arrays, against C from Python")
    print(f"{'':>18} {'-- compiled loop --':>28} {'------- from Python -------':>36}")
    print(f"{'model':>18} {'numba':>10} {'C':>10} {'ratio':>7} {'numba':>10} {'C':>10} {'ratio':>7} "
          f"{'19-arg':>7} {'step':>10} {'|numba-C|':>10}")
    for k, v in res["kernel"].items():
        print(f"{k:>18} {v['kernel_us_per_cycle']:10.3f} {v['c_us_per_cycle']:10.3f} "
              f"{v['ratio_to_c']:7.2f} {v['from_python_us_per_cycle']:10.3f} "
              f"{v['c_from_python_us_per_cycle']:10.3f} {v['from_python_ratio_to_c']:7.2f} "
              f"{v['unpacked_ratio_to_c']:7.2f} {v['step_us_per_cycle']:10.3f} "
              f"{v['outputs_agree']:10.2g}")
    for k, v in res["platform"].items():
        print(f"{k:>18} {v['kernel_us_per_cycle']:10.3f} {'':>10} {'':>7} "
              f"{v['step_us_per_cycle']:10.3f}   kernel {100 * v['kernel_fraction_of_16384Hz_period']:.1f} % "
              f"/ step {100 * v['step_fraction_of_16384Hz_period']:.1f} % of the 16384 Hz period")
    for k, v in res["paced"].items():
        for who in ("runner", "c_loop"):
            s = v[who]
            print(f"{k} {who:>7}: {s['overruns']}/{s['blocks']} overruns "
                  f"({100 * s['overrun_rate']:.3f} %), lateness p50 {s['p50_us']:.1f} us "
                  f"p99 {s['p99_us']:.1f} us max {s['max_us']:.1f} us")
        ratio = v["overrun_ratio_to_c"]
        print(f"{k} overrun rate vs C loop: {'n/a (C had none)' if ratio is None else f'{ratio:.2f}x'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
