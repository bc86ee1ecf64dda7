"""Serve a world's ADC and DAC cards over Zenoh (the ``rts sim`` daemon's core).

A :class:`CardServer` takes any object with the world interface
(``rate``, ``platforms``, ``cards(platform)``, ``step(dac, n)``) and stands
where the I/O chassis stand: for each served platform ("card host") it
publishes one ADC block per ADC card per block period and takes one DAC
block per DAC card, following ``docs/protocol.md``.

Two clocks:

``realtime``
    Blocks are paced by the wall clock (absolute deadlines, sleep then a
    short spin). After publishing ADC block k the server sleeps until it
    must step the world to make block k+1 on time (the next deadline less
    the 90th percentile of recent step times, and never less than half a
    period after block k went out), then takes the DAC blocks that came
    meanwhile: they wait in a ring buffer of Zenoh's, so that no thread of
    the server wakes for them (on a small machine each wake-up costs tens of
    microseconds, and the code after it runs cold). A DAC block that has not
    arrived by then is counted as missed and handed to the world as
    ``None``: its card holds its last output sample, as an empty DAC FIFO
    does, until the world's AI-chassis watchdog zeroes it. The server never
    waits longer. Under SCHED_FIFO, between the publication and that sleep,
    the server makes the part of the next step that no DAC block moves, at
    the lowest real-time priority, below the runners'
    (:meth:`sim_hw.world.World.prepare`), so that less is left after the
    answers. The server itself belongs above the runners, as the cards it
    stands for never wait for the models (``rts sim --rt-priority``, one
    above ``rts run``'s). Answer times are those of the answers'
    publication, from the Zenoh timestamp their sender gives them
    (:func:`drivers.zsession.make_config` turns timestamping on).
``lockstep``
    A virtual clock: ADC block k+1 is made only once every served DAC card
    has answered ADC block k. While it waits, the server re-sends block k
    every ``resend`` seconds so that a runner started (or restarted) late
    picks it up. Deterministic and as fast as the link allows.

A DAC block whose cycle stamp is not the one expected, whose header is
malformed, or whose protocol version is incompatible is counted and
dropped, never applied.
"""

from __future__ import annotations

import ctypes
import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh

from drivers import wire
from drivers.base import BadBlock
from drivers.zenoh_entities import realtime_publisher, request, undeclare_all

#: Realtime: how many recent world steps estimate how long the next one takes.
STEP_HISTORY = 256
#: Realtime: DAC blocks a served platform's ring buffer holds (the oldest go first).
DAC_RING = 64
#: Realtime under SCHED_FIFO: the priority of the world's next step made ahead, the lowest,
#: below any runner's and above everything ordinary (:func:`_ahead_priority`).
AHEAD_PRIORITY = 1
#: Seconds between the Unix and GPS epochs, and the GPS-UTC offset since 2017.
_GPS_EPOCH_UNIX = 315_964_800
_LEAP_SECONDS = 18


def gps_now_ns() -> int:
    """The current GPS time in nanoseconds (GPS = UTC + 18 s since 2017)."""
    return time.time_ns() - (_GPS_EPOCH_UNIX - _LEAP_SECONDS) * 1_000_000_000


@dataclass
class ServerStats:
    """What the card server counted.

    Attributes
    ----------
    blocks : int
        ADC blocks made (world steps).
    dac_applied : int
        DAC blocks received with the right stamp and applied.
    dac_missed : int
        Realtime only: DAC blocks absent at their deadline (output held).
    dac_bad_stamp : int
        DAC blocks dropped for a wrong cycle stamp.
    dac_malformed : int
        DAC blocks dropped for a malformed header, card or shape.
    dac_version : int
        DAC blocks dropped for an incompatible protocol version.
    resent : int
        Lockstep only: ADC blocks sent again while waiting for a runner.
    last_error : str
        The text of the last drop, naming what was wrong.
    lateness_s : list of float
        Realtime only: how late each block was published after its deadline.
    cycles : list of int
        Realtime only: the cycle stamp of each block published (as ``lateness_s``).
    answer_s : dict
        Realtime only: for each served DAC card, ``"<platform>/dac<n>"``, the
        time from each ADC block's publication to the publication of the DAC
        block that answers it (its sender's Zenoh timestamp; NaN if none
        came, or it carried no timestamp), as ``lateness_s``. An answer that
        came after the world had stepped on without it (a missed block) is
        recorded too, when it comes within a few blocks.
    applied : dict
        Realtime only: per served DAC card, as ``answer_s``, whether the
        answer to each block was there when the world stepped.
    """

    blocks: int = 0
    dac_applied: int = 0
    dac_missed: int = 0
    dac_bad_stamp: int = 0
    dac_malformed: int = 0
    dac_version: int = 0
    resent: int = 0
    last_error: str = ""
    lateness_s: list[float] = field(default_factory=list)
    cycles: list[int] = field(default_factory=list)
    answer_s: dict[str, list[float]] = field(default_factory=dict)
    applied: dict[str, list[bool]] = field(default_factory=dict)

    def lateness_percentiles(self) -> dict[str, float]:
        """p50, p99 and max publication lateness in microseconds (realtime)."""
        if not self.lateness_s:
            return {"p50_us": float("nan"), "p99_us": float("nan"), "max_us": float("nan")}
        lat = np.asarray(self.lateness_s) * 1e6
        return {"p50_us": float(np.percentile(lat, 50)), "p99_us": float(np.percentile(lat, 99)),
                "max_us": float(lat.max())}

    def answer_percentiles(self) -> dict[str, dict[str, float]]:
        """Per DAC card: p50, p99 and max answer time in microseconds, and answers never seen."""
        out = {}
        for card, times in self.answer_s.items():
            t = np.asarray(times) * 1e6
            seen = t[np.isfinite(t)]
            out[card] = {"p50_us": float(np.percentile(seen, 50)) if seen.size else float("nan"),
                         "p99_us": float(np.percentile(seen, 99)) if seen.size else float("nan"),
                         "max_us": float(seen.max()) if seen.size else float("nan"),
                         "never": int(t.size - seen.size)}
        return out

    def save_timing(self, path) -> None:
        """Write the realtime per-block record to an ``.npz`` file.

        Arrays: ``cycle`` (int64), ``lateness_s``, and ``answer_s/<platform>/dac<n>``
        and ``applied/<platform>/dac<n>`` for each served DAC card, one
        element per published block.
        """
        n = len(self.cycles)
        arrays = {"cycle": np.asarray(self.cycles, np.int64),
                  "lateness_s": np.asarray(self.lateness_s[:n])}
        arrays.update({f"answer_s/{card}": np.asarray(t[:n]) for card, t in self.answer_s.items()})
        arrays.update({f"applied/{card}": np.asarray(a[:n], bool)
                       for card, a in self.applied.items()})
        np.savez(path, **arrays)


class CardServer:
    """Publish a world's ADC blocks and apply its DAC blocks over Zenoh.

    Parameters
    ----------
    world : object
        Anything with the world interface (see ``sim_hw.world.World``).
    session : zenoh.Session
        An open session (see :func:`drivers.zsession.make_config`); the
        server does not close it.
    ifo : str
        Site prefix in the key expressions, e.g. ``"X1"``.
    block : int
        Samples per block.
    clock : {"realtime", "lockstep"}
    platforms : list of str, optional
        Platforms (card hosts) to serve; the others are stepped with zero DAC
        outputs and their ADC blocks are not published. Default: all.
    start_cycle : int, optional
        Card-rate cycle count of the first sample. Default: the current GPS
        second.
    resend : float
        Lockstep: seconds between re-sends of an unanswered ADC block.
    spin : float
        Realtime: seconds before each deadline at which sleeping gives way to
        spinning. The pacing thread's timer slack is set to 1 µs (Linux), so
        that an idle machine wakes it within a few µs of the time asked for
        rather than the default 50 µs late; the spin covers the rest, and
        costs the machine that fraction of a core. It also comes off the
        time the runners have to answer (the world steps before it spins):
        at 1024 blocks a second, 0.1 ms left 1-3 % more of the answers late
        than 30 µs (at 2048 and 16384 Hz), and took 5 % of a core more.
    """

    def __init__(self, world, session: zenoh.Session, ifo: str, *, block: int,
                 clock: str = "lockstep", platforms: list[str] | None = None,
                 start_cycle: int | None = None, resend: float = 0.05, spin: float = 3e-5):
        if clock not in ("realtime", "lockstep"):
            raise ValueError(f"clock {clock!r}: expected 'realtime' or 'lockstep'")
        if block < 1:
            raise ValueError(f"block size {block}: expected at least 1 sample")
        self.world, self.session, self.ifo = world, session, ifo
        self.block, self.clock, self.resend, self.spin = int(block), clock, resend, spin
        self.rate = int(world.rate)
        self.platforms = list(world.platforms)
        served = self.platforms if platforms is None else list(platforms)
        unknown = [p for p in served if p not in self.platforms]
        if unknown:
            raise ValueError(f"platforms {unknown} are not in the world (it has {self.platforms})")
        self.served = served
        self.specs = {p: world.cards(p) for p in self.platforms}
        if start_cycle is None:
            start_cycle = (gps_now_ns() // 1_000_000_000) * self.rate
        self.cycle = int(start_cycle)
        self.stats = ServerStats()
        # realtime, the serving thread's alone: the block whose answers are awaited, those in
        self._rt_cycle: int | None = None
        self._rt_got: dict = {}
        self._dac_rings: list = []      # realtime: (subscriber, handler) per served platform
        self._lock = threading.RLock()
        self._ls_active = False
        self._ls_waiting = False
        self._ls_got: dict = {}
        self._ls_done = threading.Event()
        self._answers_needed = self._needed()
        self._last_dac = {p: [np.zeros((self.block, s.channels), np.int32) for s in self.specs[p][1]]
                          for p in self.platforms}
        self._published: dict[int, tuple[int, float]] = {}   # realtime: cycle -> (row, time.time())
        self._adc_pubs: dict[str, list] = {}
        self._entities: list = []
        self._declare()

    # ------------------------------------------------------------ Zenoh side

    def _declare(self) -> None:
        for p in self.served:
            adc_specs, dac_specs = self.specs[p]
            self._adc_pubs[p] = [
                realtime_publisher(self.session, wire.card_key(self.ifo, p, f"adc/{s.index}"))
                for s in adc_specs
            ]
            self._entities += self._adc_pubs[p]
            self._entities.append(self.session.declare_queryable(
                wire.card_key(self.ifo, p, "info"), self._info_handler(p)))
            key, handler = wire.card_key(self.ifo, p, "dac/*"), self._dac_handler(p, dac_specs)
            if self.clock == "realtime":
                sub = self.session.declare_subscriber(key, zenoh.handlers.RingChannel(DAC_RING))
                self._dac_rings.append((sub, handler))
            else:
                sub = self.session.declare_subscriber(key, handler)
            self._entities.append(sub)
            self._entities.append(self.session.liveliness().declare_token(
                wire.card_key(self.ifo, p, "alive")))

    def _info_handler(self, platform: str):
        adc_specs, dac_specs = self.specs[platform]

        def card(s):
            return {"index": s.index, "model": s.model, "channels": s.channels, "bits": s.bits,
                    "rate": s.rate, "fraction_bits": s.fraction_bits}

        info = wire.card_set_info(platform, self.rate, self.block, self.clock,
                                  [card(s) for s in adc_specs], [card(s) for s in dac_specs])

        def handler(query: zenoh.Query) -> None:
            if request(query, "info request") is not None:
                query.reply(query.key_expr, wire.encode_json(info))

        return handler

    def _dac_handler(self, platform: str, dac_specs):
        by_index = {s.index: s for s in dac_specs}
        position = {s.index: pos for pos, s in enumerate(dac_specs)}
        where = wire.card_key(self.ifo, platform, "dac")

        def handler(sample: zenoh.Sample) -> None:
            try:
                blk = wire.decode_card_block(sample.payload.to_bytes(), wire.DAC, where, by_index,
                                             self.block)
            except wire.ProtocolMismatch as exc:
                self.stats.dac_version += 1
                self.stats.last_error = f"{where}: {exc}"
                return
            except BadBlock as exc:
                self.stats.dac_malformed += 1
                self.stats.last_error = str(exc)
                return
            pos = position[blk.card]
            if self.clock == "lockstep":
                self._ls_offer(platform, pos, blk.cycle, blk.data.astype(np.int32))
            else:
                ts = sample.timestamp
                self._rt_offer(platform, pos, blk.cycle, blk.data.astype(np.int32),
                               float("nan") if ts is None else ts.get_time().timestamp())

        return handler

    def close(self) -> None:
        """Undeclare everything the server declared (the session stays open)."""
        undeclare_all(self._entities)
        self._entities.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ stepping

    def _publish(self, adc: dict, cycle: int) -> None:
        self._send(self._frames(adc, cycle))

    def _frames(self, adc: dict, cycle: int) -> list:
        """The ADC blocks of every served card, encoded, with their publishers."""
        gps_ns = wire.cycle_to_gps_ns(cycle, self.rate)
        return [(pub, wire.encode_block(wire.ADC, spec.index, self.rate, cycle, gps_ns,
                                        np.asarray(counts, np.int32)))
                for p in self.served
                for spec, pub, counts in zip(self.specs[p][0], self._adc_pubs[p], adc[p])]

    @staticmethod
    def _send(frames: list) -> None:
        # Put back to back: the first wakes Zenoh's transmit task, the others join its
        # batch (about 1 us each instead of a wake-up each).
        for pub, frame in frames:
            pub.put(frame)

    def _rt_offer(self, platform, pos, cycle, counts, published) -> None:
        """Realtime: take one DAC answer (``published``: its sender's time, Unix s).

        An answer to the block awaited is kept; one to another block (late,
        or of a wrong stamp) is counted and dropped. Either way its time is
        recorded against the block it answers, if that went out recently.
        Called on the serving thread, as it drains the rings.
        """
        sent = self._published.get(cycle)
        if sent is not None:
            times = self.stats.answer_s[f"{platform}/dac{self.specs[platform][1][pos].index}"]
            if times[sent[0]] != times[sent[0]]:  # NaN: the first answer to that block
                times[sent[0]] = published - sent[1]
        if cycle != self._rt_cycle:
            self.stats.dac_bad_stamp += 1
            self.stats.last_error = (
                f"{wire.card_key(self.ifo, platform, 'dac')}/{pos}: cycle stamp {cycle}, "
                f"expected {self._rt_cycle}")
            return
        self._rt_got[(platform, pos)] = counts

    def _needed(self) -> set:
        return {(p, pos) for p in self.served for pos in range(len(self.specs[p][1]))}

    def _dac_for_next_step(self, got: dict, missing: set = frozenset()) -> dict:
        """The ``dac`` argument of the next world step.

        A card whose answer is missing gets ``None``: the world's card then
        holds its last output sample (an empty FIFO) until its AI-chassis
        watchdog zeroes it. Platforms not served get zeros.
        """
        for (p, pos), counts in got.items():
            self._last_dac[p][pos] = counts
        self.stats.dac_applied += len(got)
        self.stats.dac_missed += len(missing)
        dac = {p: list(self._last_dac[p]) for p in self.platforms}
        for p, pos in missing:
            dac[p][pos] = None
        return dac

    def serve(self, blocks: int | None = None, stop: threading.Event | None = None) -> ServerStats:
        """Run the cards until ``blocks`` ADC blocks were made or ``stop`` is set.

        Parameters
        ----------
        blocks : int, optional
            Number of ADC blocks to make; forever if None.
        stop : threading.Event, optional
            Set it from another thread (or a signal handler) to stop.

        Returns
        -------
        ServerStats
        """
        stop = stop or threading.Event()
        if self.clock == "lockstep":
            self._serve_lockstep(blocks, stop)
        else:
            self._serve_realtime(blocks, stop)
        return self.stats

    def _serve_lockstep(self, blocks, stop) -> None:
        # The answers are taken, and the next block made, on the Zenoh thread that
        # delivers the last answer: one thread hand-off less per block.
        with self._lock:
            self._ls_limit = None if blocks is None else self.stats.blocks + blocks
            self._ls_done.clear()
            self._ls_active = True
            if not self._ls_waiting:
                self._ls_make({p: list(self._last_dac[p]) for p in self.platforms})
            elif self._answers_needed - self._ls_got.keys():
                # a block of an earlier serve() still waits for answers
                self._publish(self._ls_adc, self.cycle)
                self._ls_sent = time.monotonic()
            else:  # ... which all came while nobody served
                self._ls_advance()
        try:
            while not stop.is_set() and not self._ls_done.wait(min(0.05, self.resend / 2)):
                with self._lock:
                    if not self._ls_done.is_set() and time.monotonic() - self._ls_sent > self.resend:
                        self._publish(self._ls_adc, self.cycle)
                        self.stats.resent += 1
                        self._ls_sent = time.monotonic()
        finally:
            with self._lock:
                self._ls_active = False
                self._ls_done.set()

    def _ls_make(self, dac) -> None:
        self._ls_adc = self.world.step(dac, self.block)
        self._publish(self._ls_adc, self.cycle)
        self.stats.blocks += 1
        self._ls_sent = time.monotonic()
        self._ls_waiting = True

    def _ls_advance(self) -> None:
        """Every answer to the pending block is in: apply them, make the next block."""
        dac = self._dac_for_next_step(self._ls_got)
        self._ls_got = {}
        self._ls_waiting = False
        self.cycle += self.block
        if self._ls_limit is not None and self.stats.blocks >= self._ls_limit:
            self._ls_active = False
            self._ls_done.set()
            return
        self._ls_make(dac)

    def _ls_offer(self, platform, pos, cycle, counts) -> None:
        with self._lock:
            if not self._ls_waiting or cycle != self.cycle:
                self.stats.dac_bad_stamp += 1
                self.stats.last_error = (
                    f"{wire.card_key(self.ifo, platform, 'dac')}/{pos}: cycle stamp {cycle}, "
                    f"expected {self.cycle if self._ls_waiting else 'none (no ADC block out)'}")
                return
            self._ls_got[(platform, pos)] = counts
            if self._ls_active and not self._answers_needed - self._ls_got.keys():
                self._ls_advance()

    def _serve_realtime(self, blocks, stop) -> None:
        _fine_timer_slack()
        needed = self._answers_needed
        period = self.block / self.rate
        dac = {p: list(self._last_dac[p]) for p in self.platforms}
        # How long the world's next step will take: the 90th percentile of the recent
        # steps, at most half a period. (A decaying maximum let one step delayed by the
        # machine's load stop the host waiting for any answer for a third of a second.)
        recent = np.zeros(STEP_HISTORY)
        step_s = 0.0
        cards = {(p, pos): f"{p}/dac{self.specs[p][1][pos].index}" for p, pos in needed}
        for name in cards.values():
            self.stats.answer_s.setdefault(name, [])
            self.stats.applied.setdefault(name, [])
        ahead = _ahead_priority(self.world)
        t0 = time.perf_counter()
        k = 0
        while not stop.is_set() and (blocks is None or k < blocks):
            started = time.perf_counter()
            # encoded before the deadline: after it, only the puts
            frames = self._frames(self.world.step(dac, self.block), self.cycle)
            recent[k % STEP_HISTORY] = time.perf_counter() - started
            if k % 32 == 0:
                step_s = min(float(np.percentile(recent[:min(k + 1, STEP_HISTORY)], 90)),
                             period / 2)
            deadline = t0 + (k + 1) * period
            # the block's row, before it goes out (after the deadline, only the puts)
            self.stats.cycles.append(self.cycle)
            for times in self.stats.answer_s.values():
                times.append(float("nan"))
            self._rt_cycle, self._rt_got = self.cycle, {}
            self._published.pop(self.cycle - 8 * self.block, None)
            rest = deadline - time.perf_counter() - self.spin
            if rest > 0:
                time.sleep(rest)
            while time.perf_counter() < deadline:
                pass
            sent = time.time()
            self._send(frames)
            self._published[self.cycle] = (len(self.stats.cycles) - 1, sent)
            self.stats.lateness_s.append(time.perf_counter() - deadline)
            self.stats.blocks += 1
            k += 1
            # The runner has until the next block must be stepped to answer.
            answer_by = t0 + (k + 1) * period - self.spin - step_s
            if ahead and answer_by > time.perf_counter():
                os.sched_setparam(0, os.sched_param(AHEAD_PRIORITY))
                self.world.prepare(self.block)
                os.sched_setparam(0, os.sched_param(ahead))
            rest = answer_by - time.perf_counter()
            if rest > 0:
                time.sleep(rest)
            for sub, handler in self._dac_rings:
                while (sample := sub.try_recv()) is not None:
                    handler(sample)
            got, self._rt_cycle = self._rt_got, None
            for key, name in cards.items():
                self.stats.applied[name].append(key in got)
            dac = self._dac_for_next_step(got, needed - got.keys())
            self.cycle += self.block


def _ahead_priority(world) -> int:
    """Realtime: this thread's SCHED_FIFO priority, to return to after making the world's next step ahead; 0: not.

    A world with ``prepare(n)`` (:meth:`sim_hw.world.World.prepare`) makes
    the half of its next step that no DAC block moves while the runners
    compute their answers: then less is left between the last answer and
    the next deadline (``bench/realtime.py`` at 16384 Hz x 16, alternating
    runs: 1-33 % of the answers late, median 14 %, against 3-41 %, median
    36 %). It is made at :data:`AHEAD_PRIORITY`, below the runners, so that
    they preempt it: at their priority it takes a CPU exactly when they need
    it (28-31 % late). The card host itself runs above them, as the cards it
    stands for do not wait for the models (``docs/deployment.md``), so "one
    below its own" would be theirs. Ordinary scheduling has no such order:
    nothing is made ahead there, nor at priority :data:`AHEAD_PRIORITY` itself.
    """
    if not hasattr(world, "prepare") or os.sched_getscheduler(0) != os.SCHED_FIFO:
        return 0
    priority = os.sched_getparam(0).sched_priority
    return priority if priority > AHEAD_PRIORITY else 0


def _fine_timer_slack() -> None:
    """Ask Linux to wake this thread within 1 µs of its timers (``PR_SET_TIMERSLACK``)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(29, 1000, 0, 0, 0)   # PR_SET_TIMERSLACK, in ns; harmless where refused
    except (OSError, AttributeError):   # not Linux: the default slack stays
        pass
