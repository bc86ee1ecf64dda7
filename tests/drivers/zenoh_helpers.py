"""Shared helpers for the Zenoh tests: free ports, sessions, card-server processes."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import zenoh

from drivers.base import DacBlock
from drivers.zsession import make_config

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def listen_session(port: int) -> zenoh.Session:
    return zenoh.open(make_config(listen=[endpoint(port)]))


def connect_session(port: int, **kw) -> zenoh.Session:
    return zenoh.open(make_config(connect=[endpoint(port)], **kw))


def answer(adc_blocks):
    """The test 'model': DAC channel j = 2 x ADC0 channel j - ADC1 channel j, per sample."""
    a0 = adc_blocks[0].counts if hasattr(adc_blocks[0], "counts") else adc_blocks[0]
    a1 = adc_blocks[1].counts if hasattr(adc_blocks[1], "counts") else adc_blocks[1]
    return [(2 * a0[:, :3] - a1[:, :3]) % 30011]


def run_model(driver, blocks, timeout=2.0):
    """Drive ``driver`` for ``blocks`` ADC sets with :func:`answer`; return what it read."""
    seen = []
    for _ in range(blocks):
        adc = driver.read_adc(timeout)
        seen.append(adc)
        counts = answer(adc)
        driver.write_dac([DacBlock(0, adc[0].cycle, adc[0].gps_ns, counts[0])])
    return seen


@contextlib.contextmanager
def server_thread(server, blocks=None):
    """Run ``server.serve`` in a thread; stop and join it on exit."""
    stop = threading.Event()
    result = {}
    t = threading.Thread(target=lambda: result.update(stats=server.serve(blocks, stop)), daemon=True)
    t.start()
    try:
        yield result
    finally:
        stop.set()
        t.join(10)


@contextlib.contextmanager
def server_process(port: int, *args: str):
    """Start ``tests.drivers.serve_standin`` listening on ``port``; SIGKILL it on exit."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.drivers.serve_standin", "--listen", endpoint(port), *args],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        line = proc.stdout.readline()
        if line.strip() != "ready":
            proc.kill()
            raise RuntimeError(f"card server did not start: {line!r} {proc.stderr.read()}")
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        proc.stdout.close()
        proc.stderr.close()


def adc_arrays(seen):
    """Turn a list of AdcBlock sets into a list of lists of arrays."""
    return [[b.counts for b in s] for s in seen]


def assert_sets_equal(got, want):
    assert len(got) == len(want)
    for k, (g, w) in enumerate(zip(got, want)):
        for c, (gc, wc) in enumerate(zip(g, w)):
            np.testing.assert_array_equal(gc, wc, err_msg=f"block {k} card {c}")


def query_until(session, key, payload, seconds=30.0):
    """Replies to a query, retried until some arrive (a new link takes a moment, many on a loaded machine)."""
    import time

    deadline = time.monotonic() + seconds
    while True:
        replies = list(session.get(key, payload=payload, timeout=0.5))
        if replies or time.monotonic() > deadline:
            return replies
        time.sleep(0.05)
