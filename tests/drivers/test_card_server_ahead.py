"""Realtime under SCHED_FIFO: the card host makes the world's next step ahead at the lowest
real-time priority, below any runner's, and only then.

Each case runs in a child process (the test process is never made
real-time), with this process's right to real-time scheduling; skipped
where there is none.
"""

import json
import os
import subprocess
import sys

from tests.drivers.zenoh_helpers import free_port
from tests.rts.daemon_proc import REPO, env
from tests.rts.test_sched import needs_rights

LOWEST = os.sched_get_priority_min(os.SCHED_FIFO)

CHILD = """
import json, os, sys
from drivers.zsession import make_config
from rts import sched
from sim_hw.card_server import CardServer
from sim_hw.world import World
import zenoh

class Watched(World):
    def prepare(self, n):
        seen.append(os.sched_getparam(0).sched_priority)
        super().prepare(n)

seen = []
priority, port = int(sys.argv[1]), int(sys.argv[2])
world = Watched.from_yaml("models/gemini_world.yaml", seed=1)
world.warm_up(4)
with zenoh.open(make_config(listen=[f"tcp/127.0.0.1:{port}"])) as s:
    with CardServer(world, s, "X1", block=4, clock="realtime", platforms=["P1"]) as server:
        if priority:
            sched.realtime(priority)
        stats = server.serve(blocks=200)
        after = os.sched_getparam(0).sched_priority
print(json.dumps({"seen": seen, "after": after, "blocks": stats.blocks,
                  "missed": stats.dac_missed, "cycle": world.cycle}))
"""


def child(priority: int) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, str(priority), str(free_port())], cwd=REPO,
                       env=env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@needs_rights
def test_under_fifo_the_next_step_is_made_ahead_at_the_lowest_priority_and_the_priority_restored():
    got = child(20)
    assert got["blocks"] == 200 and got["missed"] == 200     # nobody answers: every card held
    assert got["cycle"] == 200 * 4                        # every prepared step was stepped
    assert len(got["seen"]) > 100 and set(got["seen"]) == {LOWEST}
    assert got["after"] == 20


@needs_rights
def test_at_the_lowest_priority_itself_nothing_is_made_ahead():
    got = child(LOWEST)
    assert got["blocks"] == 200 and got["seen"] == [] and got["after"] == LOWEST


def test_under_ordinary_scheduling_nothing_is_made_ahead():
    got = child(0)
    assert got["blocks"] == 200 and got["seen"] == [] and got["cycle"] == 200 * 4
