"""Real-time scheduling of a daemon's threads (``SCHED_FIFO``), as a front end's cycle runs.

A LIGO front end runs its cycle on a core taken away from Linux, where
nothing else runs. On a small shared machine the daemons cannot have cores
of their own, but they can come first: a thread under ``SCHED_FIFO`` runs as
soon as it is woken, before any ordinary thread (the DAQ recorder, a
channel tool, a compiler), and is not preempted by them
(``bench/realtime.py`` measures what that gives; see ``docs/deployment.md``).

Linux throttles real-time threads to ``kernel.sched_rt_runtime_us`` of
every second (95 % by default), so a runaway thread cannot lock the
machine up. Setting the policy needs root, ``CAP_SYS_NICE`` or an
``RLIMIT_RTPRIO`` at least the priority asked (systemd's ``LimitRTPRIO=``).
"""

from __future__ import annotations

import argparse
import os

#: Linux's highest ``SCHED_FIFO`` priority.
MAX_PRIORITY = 99


def add_argument(parser) -> None:
    """The ``--rt-priority N`` option of the daemons' command lines."""
    parser.add_argument("--rt-priority", type=_priority_argument, metavar="N",
                        help="run the daemon's threads under SCHED_FIFO at priority N "
                             f"(1-{MAX_PRIORITY}; needs root, CAP_SYS_NICE or LimitRTPRIO)")


def check_priority(priority: int) -> int:
    """``priority`` if it is a ``SCHED_FIFO`` priority (1 to :data:`MAX_PRIORITY`).

    Raises
    ------
    ValueError
        Out of range; the message gives the range.
    """
    if not 1 <= priority <= MAX_PRIORITY:
        raise ValueError(f"real-time priority {priority}: expected 1 to {MAX_PRIORITY}")
    return priority


def _priority_argument(text: str) -> int:
    try:
        return check_priority(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer from 1 to {MAX_PRIORITY}") from None


def thread_ids() -> list[int]:
    """Kernel ids of every thread of this process (``/proc/self/task``)."""
    return [int(t) for t in os.listdir("/proc/self/task")]


def realtime(priority: int) -> list[int]:
    """Put every thread of this process under ``SCHED_FIFO`` at ``priority``.

    Threads started afterwards inherit the policy from the thread that
    starts them; processes started before (a DAQ recorder) keep theirs.

    Parameters
    ----------
    priority : int
        1 to :data:`MAX_PRIORITY`.

    Returns
    -------
    list of int
        The kernel ids of the threads now real-time.

    Raises
    ------
    ValueError
        A priority out of range.
    PermissionError
        This process may not use real-time scheduling; the message says what
        grants it. No thread is left changed.
    """
    param = os.sched_param(check_priority(priority))
    done = []
    for tid in thread_ids():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:    # the thread ended meanwhile
            continue
        except PermissionError:
            for t in done:   # all or nothing: a half real-time daemon would be worse than none
                os.sched_setscheduler(t, os.SCHED_OTHER, os.sched_param(0))
            raise PermissionError(
                f"SCHED_FIFO priority {priority} refused: run as root, with CAP_SYS_NICE, or "
                f"with an RLIMIT_RTPRIO of at least {priority} (systemd: LimitRTPRIO={priority}; "
                f"ulimit -r {priority})") from None
        done.append(tid)
    return done


def ordinary() -> None:
    """Put every thread of this process back under ordinary scheduling (``SCHED_OTHER``).

    Threads and processes started afterwards are ordinary too; this needs
    no right.
    """
    for tid in thread_ids():
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except ProcessLookupError:    # the thread ended meanwhile
            continue


def policy(tid: int = 0) -> tuple[str, int]:
    """A thread's policy and priority, e.g. ``("fifo", 40)`` (``tid`` 0: the caller)."""
    names = {os.SCHED_OTHER: "other", os.SCHED_FIFO: "fifo", os.SCHED_RR: "rr",
             os.SCHED_BATCH: "batch", os.SCHED_IDLE: "idle"}
    return names.get(os.sched_getscheduler(tid), "?"), os.sched_getparam(tid).sched_priority
