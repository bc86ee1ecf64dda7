"""GEMINI in real time: the world daemon and two platform daemons, real processes on loopback.

For each setting (2048 Hz with 2-sample blocks, the paper's DAC rate, and
16384 Hz with 16-sample blocks) this starts, as an operator would::

    rts sim models/gemini_world.yaml --clock realtime --rate R --block B --listen EP0 --rt-priority 51
    rts run gemini_p1_et.yaml --card-host P1 --connect EP0 --listen EP1 --record DIR --rt-priority 50
    rts run gemini_p2_et.yaml --card-host P2 --connect EP0 --listen EP2 --record DIR --rt-priority 50

closes the loops with the operator's closing plan (``models.closed_loop``),
resets the diagnostics (DIAG_RESET), and measures ``--seconds`` of real time.
The 2048 Hz setting runs the model files of ``models/``; any other is
generated into a temporary directory by the models' own generators
(``models.write_foton``, ``models.write_models``) at that rate and block.

Per daemon, over the measured span: overruns (OVERRUN_CNT, count and
fraction of blocks), CPU_METER (median and largest of the once-a-second
readings) and CPU_METER_MAX, ADC_WAIT, STATE_WORD (ORed over the readings),
the watchdog state, and the daemon's answer time as the card host saw it:
from the publication of each ADC block to the publication of the DAC block
that answers it (by the daemon's Zenoh timestamp), p50/p99/max, and how many
answers were not there when the world had to step on without them (late or
never). Of the world: its own
publication lateness p50/p99/max (behind its wall-clock deadline) and the DAC
blocks it had to hold. Of every process: CPU used (its children included,
the DAQ recorder among them), in percent of one core. The load average of the
machine is printed beside the figures: the machine is shared, and the
figures mean what they mean at that load.

The floors these figures are measured against, in the same run: the deadline
itself (one block period); the CPU the machine gives right now, measured
before each setting as the cores that one busy loop per CPU obtains in 2 s
(``cores_available``; on a shared machine far less than ``os.cpu_count()``),
against the cores the three processes used; and, before each setting, the
same three processes with bare Zenoh and no work (``bench/zenoh_chain.py``,
for ``--floor-seconds``): how many answers even they have in time, their
answer time and their CPU (under ordinary scheduling: the floor is what the
link and the machine give by themselves). For the link alone,
``bench/transport.py``. With ``--rt-priority N`` the platform daemons run at
N and the card host at N + 1, as the cards it stands for never wait for the
models (``docs/deployment.md``); the bench's own threads run at N + 2 while
the daemons run, so that its once-a-second readings are answered however
loaded the machine is.

Usage: ``python bench/realtime.py [--seconds 60] [--settings 2048x2,16384x16]
[--floor-seconds 10] [--open-loop] [--no-record] [--rt-priority 50] [--keep DIR] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import zenoh_chain  # noqa: E402  (bench/, beside this file)
from models import write_models as wm  # noqa: E402
from models.closed_loop import MODES  # noqa: E402
from rts import sched  # noqa: E402
from rts.demo import close_loops, wait_daemons, wait_model_time  # noqa: E402
from rts.model import load  # noqa: E402

WORLD = REPO / "models" / "gemini_world.yaml"
STEMS = MODES["et"]                     # platform -> model-file stem
STARTUP_TIMEOUT = 180.0                 # a fresh clone compiles the kernels first
REQUEST_TIMEOUT = 30.0
READING_TIMEOUT = 5.0                   # the once-a-second readings during the span
SETTLE_S = 2.0                          # after the closing plan, before the span
DEFAULT_RT_PRIORITY = 50                # the daemons' SCHED_FIFO priority (rts.sched)
WD_OK = 1                               # DACKILL _STATE: 1 = OK (monitoring)


def model_files(rate: int, block: int, where: Path) -> Path:
    """The directory holding the ET model files (and their foton files) for a setting.

    ``models/`` itself when its files are at ``rate`` and ``block``; otherwise
    both are generated into ``where`` by the models' generators, and the
    closing plan is checked to be the one ``models/`` gives (same filter
    modules and designed FMs), since :func:`models.closed_loop.closing_plan`
    reads ``models/foton``.
    """
    first = load(wm.MODELS_DIR / f"{STEMS['P1']}.yaml")
    if (first.rate, first.block) == (rate, block):
        return wm.MODELS_DIR
    from models import write_foton
    from models.inputs import BudgetInputs
    from sim_hw.world import World

    foton_dir = where / "foton"
    with open(os.devnull, "w") as quiet:
        stdout, sys.stdout = sys.stdout, quiet
        try:
            rc = write_foton.main(["--out", str(foton_dir), "--rate", str(rate), "--block", str(block)])
        finally:
            sys.stdout = stdout
    if rc != 0:
        raise RuntimeError(f"models.write_foton rejected the design at {rate} Hz, block {block}")
    inputs = BudgetInputs.from_world(rate=rate, block=block)
    world = World(inputs.p, rate=rate)
    for stem in STEMS.values():
        (where / f"{stem}.yaml").write_text(
            wm.dumps_model(wm.model_document(stem, inputs, world), stem))
        if wm.closing_sequence(stem, foton_dir=foton_dir) != wm.closing_sequence(stem):
            raise RuntimeError(f"{stem} at {rate} Hz has other designed FMs than models/foton: "
                               "the closing plan does not apply")
    return where


class Processes:
    """The daemons of one setting; each stopped on exit, whatever happened."""

    def __init__(self, logs: Path):
        self.logs = logs
        self.procs: dict[str, subprocess.Popen] = {}
        self._files = []

    def start(self, name: str, args: list[str]) -> None:
        log = open(self.logs / f"{name}.log", "w")
        self._files.append(log)
        self.procs[name] = subprocess.Popen(
            [sys.executable, "-m", "rts.cli", *args], cwd=REPO, stdout=subprocess.PIPE,
            stderr=log, text=True, env={**os.environ, "PYTHONPATH": str(REPO)})

    def check(self) -> None:
        for name, p in self.procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"{name} exited with status {p.returncode} "
                                   f"(see {self.logs / (name + '.log')})")

    def stop(self, name: str, timeout: float = 60.0) -> str:
        """SIGINT, wait; the process's standard output."""
        p = self.procs[name]
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        try:
            out, _ = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate(timeout=10)
        return out or ""

    def close(self) -> None:
        for name, p in self.procs.items():
            if p.poll() is None:
                self.stop(name, timeout=20)
        for f in self._files:
            f.close()


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process and all its descendants (from /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    stats = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            stats[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        if p in stats:
            total += stats[p][1]
        todo += [c for c, (ppid, _) in stats.items() if ppid == p]
    return total


_SPIN = ("import time\nt=time.perf_counter()+{s}\nc=time.process_time()\n"
         "while time.perf_counter()<t: pass\nprint((time.process_time()-c)/{s})")


def cores_available(seconds: float = 2.0) -> float:
    """CPU cores this machine gives right now: the sum of what one busy loop per CPU obtains."""
    loops = [subprocess.Popen([sys.executable, "-c", _SPIN.format(s=seconds)],
                              stdout=subprocess.PIPE, text=True) for _ in range(os.cpu_count())]
    return sum(float(p.communicate(timeout=60)[0]) for p in loops)


def _ask(client, timeout, *names) -> dict:
    """``client.get(*names)`` with its own timeout."""
    saved, client.timeout = client.timeout, timeout
    try:
        return client.get(*names)
    finally:
        client.timeout = saved


def _pct(x, unit=1e6) -> dict:
    x = np.asarray(x, float) * unit
    x = x[np.isfinite(x)]
    if not x.size:
        return {"p50_us": None, "p99_us": None, "max_us": None}
    return {"p50_us": float(np.percentile(x, 50)), "p99_us": float(np.percentile(x, 99)),
            "max_us": float(x.max())}


def run_setting(rate: int, block: int, seconds: float, work: Path, close: bool,
                record: bool, rt_priority: int = 0) -> dict:
    """Run the three daemons at one setting; the figures of the measured span."""
    where = model_files(rate, block, work)
    cores = cores_available()
    models = {pl: load(where / f"{stem}.yaml") for pl, stem in STEMS.items()}
    ports = [zenoh_chain.free_port() for _ in range(3)]
    eps = [f"tcp/127.0.0.1:{p}" for p in ports]
    timing = work / "timing.npz"
    procs = Processes(work)
    rt = ["--rt-priority", str(rt_priority)] if rt_priority else []
    rt_cards = ["--rt-priority", str(rt_priority + 1)] if rt_priority else []
    try:
        procs.start("world", ["sim", str(WORLD), "--clock", "realtime", "--rate", str(rate),
                              "--block", str(block), "--listen", eps[0], "--timing", str(timing),
                              *rt_cards])
        for k, (pl, m) in enumerate(models.items(), start=1):
            snap = work / f"{m.name}.snap"
            shutil.copy2(wm.SNAP_DIR / f"{m.name}_safe.snap", snap)
            procs.start(m.name, ["run", str(where / f"{STEMS[pl]}.yaml"), "--card-host", pl,
                                 "--connect", eps[0], "--listen", eps[k], "--settings", str(snap),
                                 "--clock", "adc", *(["--record", str(work)] if record else []),
                                 *rt])
        if rt_priority:
            # above the daemons and the cards, as an operator's tool must be answered even by
            # overloaded daemons (it asks once a second); ordinary, it got no answer in a minute
            sched.realtime(rt_priority + 2)
        ch = wait_daemons(eps, [m.name for m in models.values()], procs, STARTUP_TIMEOUT)
        try:
            clients = {name: c for (_, name), c in ch.clients.items()}
            first = clients[models["P1"].name]
            if close:
                close_loops(ch, models, STEMS, rate, procs, settle=SETTLE_S)
            else:
                wait_model_time(ch, first, 1.0, rate, procs)
            for m in models.values():
                clients[m.name].put(f"{m.fec_prefix}DIAG_RESET", 1)
            load0 = os.getloadavg()
            cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.procs.items()}
            t0 = time.monotonic()
            c0 = int(ch.status(first)["cycle"])
            samples = {m.name: [] for m in models.values()}
            unanswered = {m.name: 0 for m in models.values()}
            while time.monotonic() - t0 < seconds:
                time.sleep(1.0)
                procs.check()
                for m in models.values():
                    f = m.fec_prefix
                    try:
                        samples[m.name].append(_ask(clients[m.name], READING_TIMEOUT,
                                                    f"{f}CPU_METER", f"{f}ADC_WAIT", f"{f}STATE_WORD"))
                    except TimeoutError:  # a daemon far behind answers late: count it, go on
                        unanswered[m.name] += 1
            c1 = int(ch.status(first)["cycle"])
            wall = time.monotonic() - t0
            cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.procs.items()}
            load1 = os.getloadavg()
            daemons = {}
            for pl, m in models.items():
                f, pre = m.fec_prefix, m.prefix
                v = _ask(clients[m.name], 3 * REQUEST_TIMEOUT, f"{f}OVERRUN_CNT",
                         f"{f}CPU_METER_MAX", f"{f}STATE_WORD", f"{f}DIAG_WORD",
                         f"{pre}{pl}_WD_STATE")
                s = samples[m.name]
                meter = [x[f"{f}CPU_METER"] for x in s] or [float("nan")]
                wait = [x[f"{f}ADC_WAIT"] for x in s] or [float("nan")]
                state = 0
                for x in s:
                    state |= int(x[f"{f}STATE_WORD"])
                daemons[m.name] = {
                    "platform": pl, "overruns": int(v[f"{f}OVERRUN_CNT"]),
                    "cpu_meter_us": {"median": float(np.median(meter)), "max": float(max(meter))},
                    "cpu_meter_max_us": float(v[f"{f}CPU_METER_MAX"]),
                    "adc_wait_us": {"median": float(np.median(wait)), "max": float(max(wait))},
                    "state_word": state | int(v[f"{f}STATE_WORD"]),
                    "diag_word": int(v[f"{f}DIAG_WORD"]),
                    "watchdog_ok": int(v[f"{pre}{pl}_WD_STATE"]) == WD_OK,
                    "readings_unanswered": unanswered[m.name],
                    "cpu_percent": 100 * (cpu1[m.name] - cpu0[m.name]) / wall,
                }
        finally:
            ch.close()
        for m in models.values():
            procs.stop(m.name)
        summary_line = procs.stop("world").strip().splitlines()
    finally:
        sched.ordinary()     # the next setting's busy loops, floor and processes start ordinary
        procs.close()
    world_summary = json.loads(summary_line[-1]) if summary_line else {}
    z = np.load(timing)
    span = (z["cycle"] >= c0) & (z["cycle"] < c1)
    blocks = int(span.sum())
    period = block / rate
    for d in daemons.values():
        answers = z[f"answer_s/{d['platform']}/dac0"][span]
        late = ~z[f"applied/{d['platform']}/dac0"][span]
        d.update({"blocks": blocks, "overrun_fraction": d["overruns"] / max(blocks, 1),
                  "answer": _pct(answers), "answers_late": int(late.sum()),
                  "answers_late_fraction": float(late.mean()) if blocks else None})
    return {
        "rate": rate, "block": block, "seconds": wall, "blocks": blocks,
        "period_us": period * 1e6, "loops_closed": close, "recording": record,
        "rt_priority": rt_priority,
        "load_average": {"start": load0, "end": load1}, "cores_available": cores,
        "cores_used": sum(cpu1[n] - cpu0[n] for n in cpu1) / wall,
        "daemons": daemons,
        "world": {"lateness": _pct(z["lateness_s"][span]),
                  "cpu_percent": 100 * (cpu1["world"] - cpu0["world"]) / wall,
                  "dac_missed_whole_run": world_summary.get("dac_missed"),
                  "blocks_whole_run": world_summary.get("blocks")},
    }


def _fmt(x, spec=".0f"):
    return "-" if x is None else format(x, spec)


def report(r: dict) -> str:
    """The figures of one setting as text."""
    la = r["load_average"]
    out = [f"{r['rate']} Hz x {r['block']} samples ({r['blocks']} blocks in {r['seconds']:.0f} s, "
           f"deadline {r['period_us']:.0f} us; loops {'closed' if r['loops_closed'] else 'open'}, "
           f"DAQ {'recorded' if r['recording'] else 'off'}, "
           + (f"SCHED_FIFO {r['rt_priority']}" if r["rt_priority"] else "ordinary scheduling")
           + f"; load average {la['start'][0]:.2f} -> {la['end'][0]:.2f}; {r['cores_used']:.2f} cores used by the "
           f"three, {r['cores_available']:.2f} available to busy loops just before)"]
    for name, d in r["daemons"].items():
        a = d["answer"]
        out.append(
            f"  {name}: overruns {d['overruns']} ({100 * d['overrun_fraction']:.3f} %)  CPU_METER "
            f"{d['cpu_meter_us']['median']:.0f}/{d['cpu_meter_us']['max']:.0f} us/cycle (median/max "
            f"of the 1 s readings)  "
            f"CPU_METER_MAX {d['cpu_meter_max_us']:.0f} us  ADC_WAIT {d['adc_wait_us']['median']:.0f}"
            f"/{d['adc_wait_us']['max']:.0f} us  STATE_WORD 0x{d['state_word']:x}  "
            f"WD {'ok' if d['watchdog_ok'] else 'TRIPPED'}  CPU {d['cpu_percent']:.0f} %"
            + (f"  ({d['readings_unanswered']} readings unanswered within {READING_TIMEOUT:g} s)"
               if d["readings_unanswered"] else ""))
        out.append(
            f"    answer p50/p99/max {_fmt(a['p50_us'])}/{_fmt(a['p99_us'])}/{_fmt(a['max_us'])} us;"
            f" late or missing {d['answers_late']} ({100 * (d['answers_late_fraction'] or 0):.3f} %)")
    w = r["world"]
    out.append(f"  world: block lateness p50/p99/max {_fmt(w['lateness']['p50_us'])}/"
               f"{_fmt(w['lateness']['p99_us'])}/{_fmt(w['lateness']['max_us'])} us  CPU "
               f"{w['cpu_percent']:.0f} %  DAC blocks held (whole run, all cards) "
               f"{w['dac_missed_whole_run']} of {w['blocks_whole_run']} blocks")
    return "\n".join(out)


def main() -> int:
    """Run the settings and print the figures (``--json``: one JSON object)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="measured span per setting")
    ap.add_argument("--settings", default="2048x2,16384x16", help="RATExBLOCK, comma-separated")
    ap.add_argument("--floor-seconds", type=float, default=10.0,
                    help="span of the bare-Zenoh floor before each setting (0: none)")
    ap.add_argument("--open-loop", action="store_true", help="leave the loops open (DACKILL tripped)")
    ap.add_argument("--no-record", action="store_true", help="do not record the DAQ lists")
    ap.add_argument("--keep", metavar="DIR", help="keep logs, timing records and recordings here")
    ap.add_argument("--rt-priority", type=int, default=DEFAULT_RT_PRIORITY, metavar="N",
                    help="the platform daemons' --rt-priority (the card host's N + 1): every "
                         "thread under SCHED_FIFO, as a front end's cycle runs (0: ordinary "
                         "scheduling)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    if args.rt_priority and not 1 <= args.rt_priority <= sched.MAX_PRIORITY - 2:
        ap.error(f"--rt-priority {args.rt_priority}: expected 0 or 1 to {sched.MAX_PRIORITY - 2} "
                 "(the card host runs at N + 1 and the bench at N + 2)")
    settings = [tuple(int(v) for v in s.split("x")) for s in args.settings.split(",")]
    results = []
    base = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="rts-realtime-"))
    try:
        for rate, block in settings:
            work = base / f"{rate}x{block}"
            work.mkdir(parents=True, exist_ok=True)
            try:
                floor = (zenoh_chain.run_chain(rate, block, args.floor_seconds)
                         if args.floor_seconds > 0 else None)
                r = run_setting(rate, block, args.seconds, work, not args.open_loop,
                                not args.no_record, args.rt_priority)
                r["floor"] = floor
            except (RuntimeError, TimeoutError, OSError, zenoh.ZError) as exc:   # the next setting still runs
                r = {"rate": rate, "block": block, "error": str(exc)}
            results.append(r)
            if not args.json:
                if "error" in r:
                    print(f"{rate} Hz x {block} samples: failed: {r['error']}", flush=True)
                else:
                    print(report(r) + ("\n  floor: " + zenoh_chain.report(floor) if floor else ""),
                          flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)
    if args.json:
        print(json.dumps({"settings": results, "cpus": os.cpu_count()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
