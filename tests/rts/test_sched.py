"""``--rt-priority``: every thread of a daemon under SCHED_FIFO, or none, and why not.

Each case runs in a child process, with this process's right to real-time
scheduling (root, ``CAP_SYS_NICE`` or an ``RLIMIT_RTPRIO``; skipped where
there is none) or with none: ``RLIMIT_RTPRIO`` 0 and, for root,
``CAP_SYS_NICE`` dropped before it starts. The test process itself is never
made real-time.
"""

import ctypes
import json
import os
import resource
import subprocess
import sys

import pytest

from rts import sched
from tests.rts.daemon_proc import MODEL, REPO, env, free_port, status

PR_CAPBSET_DROP = 24
CAP_SYS_NICE = 23

CHILD = """
import json, sys, threading
from rts import sched
gate = threading.Event()
before = threading.Thread(target=gate.wait); before.start()
try:
    sched.realtime(int(sys.argv[1]))
    outcome = "done"
except PermissionError as exc:
    outcome = str(exc)
after = threading.Thread(target=gate.wait); after.start()
policies = {tid: sched.policy(tid) for tid in sched.thread_ids()}
after_policy = sched.policy(after.native_id)
sched.ordinary()
back = [sched.policy(tid) for tid in sched.thread_ids()]
gate.set()
print(json.dumps({"outcome": outcome, "policies": list(policies.values()),
                  "after": after_policy, "back": back}))
"""


def no_real_time_rights():
    """``preexec_fn``: the child may not use real-time scheduling at all."""
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    if os.geteuid() == 0:   # root's right is CAP_SYS_NICE: out of the bounding set, gone at exec
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP, CAP_SYS_NICE)")


def may_use_real_time() -> bool:
    """Whether a child of this process may run under SCHED_FIFO at priority 10."""
    probe = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


needs_rights = pytest.mark.skipif(not may_use_real_time(),
                                  reason="this process has no right to real-time scheduling")


def child(priority: int, rights: bool) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, str(priority)], cwd=REPO, env=env(),
                       preexec_fn=None if rights else no_real_time_rights,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@needs_rights
def test_every_thread_and_those_started_after_run_fifo():
    got = child(10, rights=True)
    assert got["outcome"] == "done"
    assert len(got["policies"]) >= 2 and all(p == ["fifo", 10] for p in got["policies"])
    assert got["after"] == ["fifo", 10]      # inherited from the thread that started it
    assert len(got["back"]) >= 3 and all(p == ["other", 0] for p in got["back"])   # sched.ordinary


def test_without_the_right_refused_naming_what_grants_it_and_no_thread_changed():
    got = child(10, rights=False)
    assert "SCHED_FIFO priority 10 refused" in got["outcome"]
    assert "CAP_SYS_NICE" in got["outcome"] and "LimitRTPRIO=10" in got["outcome"]
    assert all(p == ["other", 0] for p in got["policies"]) and got["after"] == ["other", 0]


@pytest.mark.parametrize("priority", [0, -1, 100])
def test_priorities_outside_fifo_range_are_refused_before_any_thread_changes(priority):
    with pytest.raises(ValueError, match="expected 1 to 99"):
        sched.realtime(priority)
    assert sched.policy() == ("other", 0)


def run_daemon(port: int, tmp_path, *extra: str, rights: bool) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "rts.cli", "run", str(MODEL), "--cards", "loopback",
           "--clock", "timer", "--listen", f"tcp/127.0.0.1:{port}",
           "--settings", str(tmp_path / "safe.snap"), *extra]
    return subprocess.Popen(cmd, cwd=REPO, env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=None if rights else no_real_time_rights)


def thread_policies(pid: int) -> set:
    return {sched.policy(int(t)) for t in os.listdir(f"/proc/{pid}/task")}


@needs_rights
def test_a_daemon_runs_its_threads_fifo_and_says_so_in_its_status(tmp_path):
    port = free_port()
    proc = run_daemon(port, tmp_path, "--rt-priority", "10", rights=True)
    try:
        st = status(port, running=True)
        assert st["state"] == "active" and st["rt_priority"] == 10
        assert thread_policies(proc.pid) <= {("fifo", 10), ("fifo", 1)}
        assert ("fifo", 10) in thread_policies(proc.pid)
    finally:
        proc.terminate()
        proc.wait(30)
    assert proc.returncode == 0, proc.stderr.read()


def test_a_daemon_refused_real_time_exits_with_the_reason_and_saves_its_settings(tmp_path):
    proc = run_daemon(free_port(), tmp_path, "--rt-priority", "10", rights=False)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert "x1tst: SCHED_FIFO priority 10 refused" in err and "LimitRTPRIO=10" in err
    assert (tmp_path / "safe.snap").is_file()        # shut down as on SIGTERM


@pytest.mark.parametrize("command", ["run", "sim"])
def test_an_out_of_range_priority_is_a_usage_error(command):
    target = str(MODEL) if command == "run" else str(REPO / "models" / "gemini_world.yaml")
    r = subprocess.run([sys.executable, "-m", "rts.cli", command, target, "--rt-priority", "0"],
                       cwd=REPO, env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "--rt-priority: '0': expected an integer from 1 to 99" in r.stderr
