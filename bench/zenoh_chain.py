"""The floor of the real-time chain: GEMINI's three processes with bare Zenoh and no work.

The same shape as ``bench/realtime.py`` runs, with everything but the link
taken out: a pacing process (the world's place) listens on one endpoint and
publishes, every block period, one ADC-sized message to each of two echo
processes (the platform daemons' places), which connect to it and answer each
message at once with a DAC-sized one. The pacer follows the card server's
realtime rule (``sim_hw.card_server``): absolute deadlines, sleep then spin the
last 100 µs, publish, sleep until the next deadline less the spin, then take
the answers that came (Zenoh ring buffers, no callback thread). No model, no
world, no recording: what is missed here, the link and this machine's
scheduling miss by themselves.

Figures per setting: answers there in time (per cent of blocks, both echoes),
answer time to the echo's publication (its Zenoh timestamp) p50/p99, the
pacer's publication lateness p50/p99, and each process's CPU in per cent of
one core.

    python bench/zenoh_chain.py [--seconds 10] [--settings 2048x2,16384x16] [--json]
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drivers import wire  # noqa: E402
from drivers.zenoh_entities import realtime_publisher  # noqa: E402
from drivers.zsession import make_config  # noqa: E402

ADC_CH, DAC_CH = 32, 16          # one PCIe-16AI64SSC and one PCIe-16AO16 per platform
PLATFORMS = ("P1", "P2")
SPIN = 1e-4
TAG = 8                          # bytes of block number at the head of every message


def free_port() -> int:
    """A TCP port free on the loopback interface now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def echo(platform: str, port: int, reply_bytes: int) -> int:
    """Child: answer every message on ``chain/<platform>/adc`` at once; ``stop`` ends it."""
    with zenoh.open(make_config(connect=[f"tcp/127.0.0.1:{port}"])) as s:
        sub = s.declare_subscriber(f"chain/{platform}/adc", zenoh.handlers.RingChannel(256))
        pub = realtime_publisher(s, f"chain/{platform}/dac")
        print("ready", flush=True)
        tail = bytes(reply_bytes - TAG)
        c0 = time.process_time()
        while True:
            raw = sub.recv().payload.to_bytes()
            if raw == b"stop":
                break
            pub.put(raw[:TAG] + tail)
        print(json.dumps({"cpu_s": time.process_time() - c0}), flush=True)
    return 0


def run_chain(rate: int, block: int, seconds: float) -> dict:
    """Pace ``seconds`` of blocks against two echo processes; the figures as a dict."""
    port = free_port()
    adc_bytes = wire.HEADER_SIZE + block * ADC_CH * 4
    dac_bytes = wire.HEADER_SIZE + block * DAC_CH * 4
    period = block / rate
    n = int(seconds / period)
    with zenoh.open(make_config(listen=[f"tcp/127.0.0.1:{port}"])) as s:
        pubs = [realtime_publisher(s, f"chain/{p}/adc") for p in PLATFORMS]
        subs = [s.declare_subscriber(f"chain/{p}/dac", zenoh.handlers.RingChannel(256))
                for p in PLATFORMS]
        procs = [subprocess.Popen([sys.executable, __file__, "--echo", p, "--port", str(port),
                                   "--reply-bytes", str(dac_bytes)],
                                  stdout=subprocess.PIPE, text=True) for p in PLATFORMS]
        try:
            for proc in procs:
                if proc.stdout.readline().strip() != "ready":
                    raise RuntimeError("bench/zenoh_chain.py: an echo process did not start")
            _until_linked(pubs, subs, adc_bytes)
            answered, answer_s, late_s = np.zeros(n, bool), np.full((n, 2), np.nan), np.zeros(n)
            payload = bytearray(adc_bytes)
            t0 = time.perf_counter() + 0.05
            c0 = time.process_time()
            for k in range(n):
                deadline = t0 + k * period
                rest = deadline - time.perf_counter() - SPIN
                if rest > 0:
                    time.sleep(rest)
                while time.perf_counter() < deadline:
                    pass
                payload[:TAG] = k.to_bytes(TAG, "little")
                frame = bytes(payload)
                sent = time.time()
                for pub in pubs:
                    pub.put(frame)
                late_s[k] = time.perf_counter() - deadline
                rest = deadline + period - SPIN - time.perf_counter()
                if rest > 0:
                    time.sleep(rest)
                got = 0
                for j, sub in enumerate(subs):
                    while (sample := sub.try_recv()) is not None:
                        if int.from_bytes(sample.payload.to_bytes()[:TAG], "little") == k:
                            got += 1
                            ts = sample.timestamp
                            if ts is not None:
                                answer_s[k, j] = ts.get_time().timestamp() - sent
                answered[k] = got == len(subs)
            cpu = {"pacer": time.process_time() - c0}
        finally:
            for pub in pubs:
                pub.put(b"stop")
            for p, proc in zip(PLATFORMS, procs):
                try:
                    out, _ = proc.communicate(timeout=10)
                    cpu[p] = json.loads(out.strip().splitlines()[-1])["cpu_s"]
                except (subprocess.TimeoutExpired, ValueError, IndexError):
                    proc.kill()
                    proc.wait()
    wall = n * period
    seen = answer_s[np.isfinite(answer_s)] * 1e6
    return {"rate": rate, "block": block, "blocks": n, "period_us": period * 1e6,
            "answered_in_time_fraction": float(answered.mean()),
            "answer_p50_us": float(np.percentile(seen, 50)) if seen.size else None,
            "answer_p99_us": float(np.percentile(seen, 99)) if seen.size else None,
            "lateness_p50_us": float(np.percentile(late_s, 50) * 1e6),
            "lateness_p99_us": float(np.percentile(late_s, 99) * 1e6),
            "cpu_percent": {k: 100 * v / wall for k, v in cpu.items()}}


def _until_linked(pubs, subs, size, timeout=10.0):
    """Ping until both echoes answer (the links and declarations are up), then drain."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for pub in pubs:
            pub.put(bytes(size))
        time.sleep(0.05)
        if all(sub.try_recv() is not None for sub in subs):
            time.sleep(0.1)
            for sub in subs:
                while sub.try_recv() is not None:
                    pass
            return
    raise RuntimeError(f"bench/zenoh_chain.py: the echo processes did not answer in {timeout:g} s")


def report(r: dict) -> str:
    """One setting's figures as a line of text."""
    cpu = "  ".join(f"{k} {v:.0f} %" for k, v in r["cpu_percent"].items())
    return (f"bare Zenoh chain {r['rate']} Hz x {r['block']} ({r['blocks']} blocks): answered in "
            f"time {100 * r['answered_in_time_fraction']:.1f} %, answer p50/p99 "
            f"{r['answer_p50_us']:.0f}/{r['answer_p99_us']:.0f} us, pacer lateness p50/p99 "
            f"{r['lateness_p50_us']:.0f}/{r['lateness_p99_us']:.0f} us; CPU {cpu}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--settings", default="2048x2,16384x16", help="RATExBLOCK, comma-separated")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--echo", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--reply-bytes", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.echo:
        return echo(args.echo, args.port, args.reply_bytes)
    results = []
    for setting in args.settings.split(","):
        rate, block = (int(v) for v in setting.split("x"))
        results.append(run_chain(rate, block, args.seconds))
        if not args.json:
            print(report(results[-1]), flush=True)
    if args.json:
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
