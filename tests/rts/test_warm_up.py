"""A block never waits for the compiler: the runner and the world compile their blocks' code first.

Each case runs in a fresh interpreter, whose numba functions have no
compiled code yet (a warm disk cache only makes compiling quick), so what
``Runner.start`` and ``World.warm_up`` compile is seen in the functions'
signatures before any block runs.
"""

import json
import subprocess
import sys

from tests.rts.daemon_proc import REPO, env

CHILD = """
import json
from drivers.inproc import InprocWorld
from rts import iop, kernel
from rts.model import load
from rts.runner import Runner
from sim_hw import world_kernel
from sim_hw.world import World

compiled = {"run_packed": kernel.run_packed, "decimate": iop._decimate,
            "upsample": iop._upsample, "world_step": world_kernel.world_step,
            "world_inputs": world_kernel.world_inputs,      # the step made ahead (World.prepare)
            "world_respond": world_kernel.world_respond}

def signatures():
    return {name: sorted(str(s) for s in f.signatures) for name, f in compiled.items()}

report = {"fresh": signatures()}
world = World.from_yaml("models/gemini_world.yaml")
models = [load("models/gemini_p1_et.yaml"), load("models/gemini_p2_et.yaml")]
block = models[0].block * models[0].oversample
world.warm_up(block)
hub = InprocWorld(world, block)
runners = [Runner(m, hub.driver(p)) for m, p in zip(models, ("P1", "P2"))]
for r in runners:
    r.start()
report["started"] = signatures()
for _ in range(40):
    for r in runners:
        r.step()
report["after_blocks"] = signatures()
print(json.dumps(report))
"""


def test_the_first_blocks_compile_nothing_the_runner_and_world_did_not_compile_before():
    out = subprocess.run([sys.executable, "-c", CHILD], cwd=REPO, env=env(),
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.splitlines()[-1])
    assert all(not sigs for sigs in report["fresh"].values()), report["fresh"]
    assert all(report["started"].values()), report["started"]
    assert report["after_blocks"] == report["started"]
