"""A card host written only from docs/protocol.md: raw Zenoh, numpy, the standard library.

It imports nothing from this project, to prove that the page is enough to
build a hardware bridge. The emulated chassis has one 8-channel ADC and one
4-channel DAC wired as a loopback cable: ADC channels 0-3 read the DAC outputs
applied during that sample; ADC channels 4-7 read a sample counter
(cycle mod 32768) that lets a reader check the sequence.

    python tests/bridge/card_emulator.py --listen tcp/127.0.0.1:PORT --clock lockstep

prints ``ready`` when it serves, and at SIGTERM one JSON line of its counters.
"""

import signal

# SIGTERM blocked before anything starts a thread (numpy's BLAS pool, Zenoh's runtime):
# every thread inherits the mask, and one thread takes the signal with sigwait (main)
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})

import argparse  # noqa: E402
import json  # noqa: E402
import queue  # noqa: E402
import struct  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

HEADER = struct.Struct("<4sBBBBHHIIIQq")  # the 40-byte header of the protocol table
VERSION = (1, 0)
ADC_CH, DAC_CH = 8, 4


def refusal(theirs):
    return (f"incompatible protocol: runner speaks rts-wire {theirs}, "
            f"this side speaks rts-wire {VERSION[0]}.{VERSION[1]} (major versions must match)")


def adc_message(cycle, rate, counts):
    samples, channels = counts.shape
    head = HEADER.pack(b"RTSB", VERSION[0], VERSION[1], 1, 2, 0, 40, samples, channels, rate,
                       cycle, cycle * 1_000_000_000 // rate)
    return head + counts.astype("<i4").tobytes()


def parse_dac(raw, block):
    """Return (cycle, counts) of a valid DAC block for card 0, or (None, reason)."""
    if len(raw) < 40:
        return None, "short"
    magic, major, minor, kind, dtype, card, hsize, n, ch, rate, cycle, gps = HEADER.unpack_from(raw)
    if magic != b"RTSB":
        return None, "magic"
    if major != VERSION[0]:
        return None, "version"
    if kind != 2 or card != 0 or dtype not in (1, 2) or hsize < 40:
        return None, "header"
    size = 2 if dtype == 1 else 4
    if n != block or ch != DAC_CH or len(raw) != hsize + n * ch * size:
        return None, "shape"
    counts = np.frombuffer(raw, "<i2" if dtype == 1 else "<i4", offset=hsize).reshape(n, ch)
    return cycle, counts.astype(np.int32)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--listen", required=True)
    ap.add_argument("--ifo", default="X1")
    ap.add_argument("--host", default="B1")
    ap.add_argument("--rate", type=int, default=2048)
    ap.add_argument("--block", type=int, default=4)
    ap.add_argument("--clock", choices=("realtime", "lockstep"), default="lockstep")
    ap.add_argument("--start-cycle", type=int, default=0)
    args = ap.parse_args()
    base = f"rts/{args.ifo}/cards/{args.host}"
    stop = threading.Event()
    # no handler, which a library could displace or a thread outside Python receive
    threading.Thread(target=lambda: (signal.sigwait({signal.SIGTERM}), stop.set()), daemon=True).start()
    counters = {"blocks": 0, "applied": 0, "missed": 0, "dropped": {}}
    inbox = queue.SimpleQueue()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("transport/link/tx/lease", "1000")
    conf.insert_json5("listen/endpoints", json.dumps([args.listen]))

    info = {"v": "1.0", "host": args.host, "rate": args.rate, "block": args.block,
            "clock": args.clock,
            "adc": [{"index": 0, "model": "PCIe-16AI64SSC", "channels": ADC_CH, "bits": 16,
                     "rate": args.rate}],
            "dac": [{"index": 0, "model": "PCIe-16AO16", "channels": DAC_CH, "bits": 16,
                     "rate": args.rate}]}

    def on_info(query):
        try:
            req = json.loads(query.payload.to_bytes()) if query.payload else {"v": "1.0"}
        except ValueError:
            req = {}
        theirs = str(req.get("v", "<none>"))
        if theirs.split(".")[0] != str(VERSION[0]):
            query.reply_err(json.dumps({"v": "1.0", "error": refusal(theirs)}).encode())
        else:
            query.reply(query.key_expr, json.dumps(info).encode())

    def on_dac(sample):
        cycle, counts = parse_dac(sample.payload.to_bytes(), args.block)
        if cycle is None:
            counters["dropped"][counts] = counters["dropped"].get(counts, 0) + 1
        else:
            inbox.put((cycle, counts))

    with zenoh.open(conf) as s:
        s.declare_queryable(f"{base}/info", on_info)
        s.declare_subscriber(f"{base}/dac/*", on_dac)
        pub = s.declare_publisher(f"{base}/adc/0", congestion_control=zenoh.CongestionControl.BLOCK,
                                  priority=zenoh.Priority.REAL_TIME, express=False)
        token = s.liveliness().declare_token(f"{base}/alive")
        print("ready", flush=True)

        held = np.zeros((args.block, DAC_CH), np.int32)
        cycle = args.start_cycle
        period = args.block / args.rate
        t0 = time.perf_counter()
        while not stop.is_set():
            counter = (cycle + np.arange(args.block)) % 32768
            counts = np.concatenate([held, np.repeat(counter[:, None], ADC_CH - DAC_CH, 1)], 1)
            msg = adc_message(cycle, args.rate, counts)
            if args.clock == "realtime":
                deadline = t0 + (counters["blocks"] + 1) * period
                time.sleep(max(0.0, deadline - time.perf_counter()))
            pub.put(msg)
            counters["blocks"] += 1
            # wait for the DAC block stamped with this cycle
            answer_by = (t0 + (counters["blocks"] + 1) * period) if args.clock == "realtime" else None
            sent = time.monotonic()
            got = None
            while got is None and not stop.is_set():
                wait = 0.01 if answer_by is None else answer_by - time.perf_counter()
                if wait <= 0:
                    break
                try:
                    c, dac = inbox.get(timeout=wait)
                except queue.Empty:
                    if answer_by is None and time.monotonic() - sent > 0.05:
                        pub.put(msg)  # lockstep re-send
                        sent = time.monotonic()
                    continue
                if c == cycle:
                    got = dac
                else:
                    counters["dropped"]["stamp"] = counters["dropped"].get("stamp", 0) + 1
            if got is None and stop.is_set():
                break
            if got is None:
                counters["missed"] += 1
                held = np.repeat(held[-1:], args.block, axis=0)  # an empty FIFO holds its last sample
            else:
                counters["applied"] += 1
                held = got
            cycle += args.block
        token.undeclare()
        print(json.dumps(counters), flush=True)


if __name__ == "__main__":
    sys.exit(main())
