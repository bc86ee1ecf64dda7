"""The per-platform daemon: one model, its cards, its channels and its DAQ.

:class:`Daemon` follows the ros2_control lifecycle:

``configure``
    Load the model, open the Zenoh session, build the card driver and the
    runner, restore the last saved settings, start serving the channels
    (``rts/<ifo>/models/<model>/...``, see :mod:`rts.channel_server`), the
    excitation service and the daemon's own status. State ``configured``.
``activate``
    Check the cards against the model, open the DAQ recording (in its own
    process; see :meth:`Daemon._open_recording`) and let blocks flow. State
    ``active``.
``run``
    Run blocks on the chosen clock until :meth:`stop`. When the ADC stops
    (no block within 100 ms) the runner sets STATE_WORD's ADC bit and the
    daemon goes to ``error``, still serving its channels; the first good
    block brings it back (``recovered``, counted) to ``active``. A block the
    runner refuses (malformed, out of sequence) is counted and the daemon
    carries on; an overrun under the ``halt`` policy stops the cycles, not
    the service.
``shutdown``
    Ramp out the excitations, finish the recording, save the settings
    (atomically), withdraw the services and the liveliness token, close the
    cards and the session. State ``finalized``.

Besides the channel keys, a daemon answers:

``rts/<ifo>/models/<model>/daemon/status``
    ``{"state", "model", "ifo", "clock", "cycle", "gps_ns", "rate",
    "recording", "daq_dropped", "settings_file", "restored", "recoveries", "bad_blocks",
    "excitations", "pid", "rt_priority"}``.
``rts/<ifo>/models/<model>/daemon/settings``
    ``{"values": {channel: value}}``, the settings a snapshot holds
    (:func:`rts.snap.is_setting`).
``rts/<ifo>/models/<model>/awg``
    Excitations (the role of LIGO's awgtpman): ``{"op": "start", "channel":
    "<module>_EXC", "waveform": ..., <parameters of rts.excitation.Excitation>,
    "client": ID}`` answers ``{"id", "start_cycle", "rate"}``; ``{"op":
    "stop", "id": N}`` or ``{"op": "stop", "client": ID}`` ramps them out.
    A client holds the liveliness token ``.../awg/clients/<ID>``; when it
    disappears (the tool exited, was interrupted or killed) its excitations
    are ramped out.
"""

from __future__ import annotations

import gc
import logging
import math
import os
import sys
import threading
import time
from dataclasses import fields
from pathlib import Path

import zenoh

from drivers import wire
from drivers.base import AdcTimeout, BadBlock, CardSpec
from drivers.zenoh_entities import request, undeclare_all
from rts import sched, snap
from rts.channel_server import ChannelServer
from rts.excitation import WAVEFORMS, Excitation
from rts.gps import gps_now, gps_ns
from rts.model import Model, load
from rts.runner import ADC_TIMEOUT, OverrunHalt, Pacer, Runner

log = logging.getLogger("rts.daemon")

#: --clock names of the command line -> the runner's clocks
CLOCKS = {"adc": "driver", "timer": "timer", "free": "free"}
#: How far ahead of the GPS time at start the first block of a timer or free clock is, s.
START_LEAD = 0.5
#: How often the daemon looks for an ADC timeout when the cards hand it their sets, s.
ADC_TICK = 0.01
#: GIL switch interval while the daemon runs, s (Python's default is 5 ms).
SWITCH_INTERVAL = 2e-4
#: How long a starting daemon waits for its card host to answer, s (a card host
#: started at the same moment may take many seconds to import on a loaded machine).
CARD_WAIT = 60.0
#: Longest a put waits for the runner to apply it before answering, s.
APPLY_TIMEOUT = 1.0
#: Excitation parameters a client may set (a file path is never read on request).
EXC_PARAMS = tuple(f.name for f in fields(Excitation)
                   if not f.name.startswith("_") and f.name not in ("file",))


def default_settings_file(model: Model) -> Path:
    """Where a daemon keeps its last saved settings when none is given.

    ``$RTS_STATE_DIR/<model>/<model>_safe.snap``, ``$RTS_STATE_DIR``
    defaulting to ``$XDG_STATE_HOME/gemini-rts`` (``~/.local/state/gemini-rts``);
    ``safe.snap`` is the name SDF gives the settings a front end starts with.
    """
    base = os.environ.get("RTS_STATE_DIR")
    if not base:
        xdg = os.environ.get("XDG_STATE_HOME") or os.path.expanduser("~/.local/state")
        base = os.path.join(xdg, "gemini-rts")
    return Path(base) / model.name / f"{model.name}_safe.snap"


class RunnerSource:
    """The runner as a channel source for :class:`ChannelServer`, safe across threads.

    Zenoh answers queries on its own threads while the daemon steps the
    runner: every access takes :attr:`lock`, which the daemon holds while a
    block runs. A write returns once the runner has applied it (at most
    :data:`APPLY_TIMEOUT`), so the reply carries the new value.
    """

    def __init__(self, runner: Runner):
        self.runner = runner
        self._setting_list = None
        self.lock = threading.RLock()
        self.block_done = threading.Condition(self.lock)

    def get(self, name: str):
        """The channel's value (``ChannelError`` if unknown)."""
        with self.lock:
            return self.runner.get(name)

    def put(self, name: str, value) -> None:
        """Validate and queue a write, then wait until the runner has applied it."""
        with self.lock:
            at = self.runner.put(name, value)
            deadline = time.monotonic() + APPLY_TIMEOUT
            while self.runner.cycle is not None and self.runner.cycle <= at:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self.block_done.wait(left)

    def channels(self, glob: str = "*") -> list[dict]:
        """Descriptions of the matching channels, with their ``testpoint`` flag.

        Without the lock: the channel table never changes once built.
        """
        return [dict(c.info(), testpoint=c.testpoint is not None)
                for c in self.runner.channels_table.match(glob)]

    def readbacks(self) -> dict:
        """Every record's value (no test points), for the 16 Hz publication.

        Read without the lock, in one vectorised pass
        (:meth:`rts.channels.ChannelTable.record_values`): the readbacks come
        from the runner's 16 Hz snapshot, which it replaces whole, and
        settings from plain numbers; each value read is one the runner held,
        as each EPICS record is on its own.
        """
        return self.runner.channels_table.record_values()

    def settings(self) -> dict:
        """The current value of every setting a snapshot holds, by name.

        A thousand settings take a millisecond or more to read: long enough
        to make a 16 kHz block late if the cycle thread waited for it. They
        are read without the lock, and read again if the runner applied
        settings meanwhile (:attr:`rts.runner.Runner.settings_version`);
        only a reader overtaken three times in a row takes the lock.
        """
        r = self.runner
        if self._setting_list is None:
            self._setting_list = [c for c in r.channels_table if snap.is_setting(
                dict(c.info(), testpoint=c.testpoint is not None))]
        for _ in range(3):
            before = r.settings_version
            if before % 2 == 0:
                values = {c.name: c.read() for c in self._setting_list}
                if r.settings_version == before:
                    return values
            time.sleep(0)
        with self.lock:
            return {c.name: c.read() for c in self._setting_list}

    @property
    def gps_ns(self):
        """GPS time (ns) of the runner's next cycle, ``None`` before the first block."""
        r = self.runner
        return None if r.cycle is None else gps_ns(r.cycle, r.rate)


class _TestpointFeed:
    """Runner sink that hands test-point blocks to the channel server."""

    def __init__(self, server: ChannelServer, names: list[str], rate: int):
        self.server, self.names, self.rate = server, names, rate

    def write_block(self, cycle, gps, data):
        """Publish one block: ``data`` rows are the samples of :attr:`names`."""
        self.server.publish_testpoints(cycle, gps, self.rate, dict(zip(self.names, data)))


class Daemon:
    """One model daemon.

    Parameters
    ----------
    model : str, pathlib.Path or Model
        The model file.
    zenoh_config : zenoh.Config
        Session configuration (see :func:`drivers.zsession.make_config`).
    cards : {"zenoh", "loopback", "replay"}
        ``zenoh``: the cards of ``card_host`` over Zenoh (``sim_hw`` or a
        hardware bridge). ``loopback``: cards that answer at once, each DAC
        channel k returned on ADC channel k of the card with the same
        number one block later (tests, demonstrations). ``replay``: the ADC
        sets of the card recording ``replay``, as fast as the model takes
        them; the daemon stops after the last (:mod:`drivers.replay`).
    card_host : str, optional
        The card set to use over Zenoh (default: the model name).
    clock : {"adc", "timer", "free"}
        ``adc``: the cards' blocks clock the model (the IOP); ``timer``: the
        runner's own wall-clock deadlines (a virtual IOP); ``free``: as
        fast as the cards deliver.
    record : path, optional
        DAQ recording: an MCAP file, or a directory in which
        ``<model>_<gps>.mcap`` is created.
    settings_file : path, optional
        The settings restored at start and saved at shutdown (default
        :func:`default_settings_file`).
    restore : bool
        Restore ``settings_file`` at start when it exists.
    ipc_wait : float, optional
        Seconds an IPC receiver waits for a sample that has not arrived (see
        :class:`drivers.zenoh_ipc.ZenohIpc`). Default: 1 s when the card host
        runs in lockstep (the receiver must not race its sender), else 0 (a
        late sample is a lost sample, counted, as in the RCG).
    autosave : float
        Seconds between checks that the settings changed; a change is saved
        to ``settings_file`` (atomically, off the cycle thread), so that a
        daemon killed without warning restarts with recent settings. 0: only
        at shutdown.
    replay : path, optional
        The card recording ``cards="replay"`` reads.
    record_adc : path, optional
        Record every ADC set the model runs to this card recording (MCAP), for
        a later replay.
    rt_priority : int, optional
        Run the daemon's threads (the cycle, Zenoh's, the readbacks) under
        ``SCHED_FIFO`` at this priority from :meth:`activate` on
        (:mod:`rts.sched`); the DAQ recorder, a process of its own started
        before, stays ordinary. Refused (``PermissionError``) where the
        process may not; default: the policy the daemon was started with.
    """

    def __init__(self, model, zenoh_config: zenoh.Config, *, cards: str = "zenoh",
                 card_host: str | None = None, clock: str = "adc", record=None,
                 settings_file=None, restore: bool = True, ipc_wait: float | None = None,
                 autosave: float = 60.0, replay=None, record_adc=None,
                 rt_priority: int | None = None):
        if clock not in CLOCKS:
            raise ValueError(f"clock {clock!r}: expected one of {', '.join(CLOCKS)}")
        if cards not in ("zenoh", "loopback", "replay"):
            raise ValueError(f"cards {cards!r}: expected 'zenoh', 'loopback' or 'replay'")
        if (cards == "replay") != (replay is not None):
            raise ValueError("a card recording to replay is given with cards='replay', and only then")
        self.replay, self.record_adc = replay, record_adc
        self.model = model if isinstance(model, Model) else load(model)
        self.zenoh_config = zenoh_config
        self.cards, self.card_host = cards, card_host or self.model.name
        self.clock = clock
        self.record_target = record
        self.settings_file = Path(settings_file) if settings_file else default_settings_file(self.model)
        self.restore = restore
        self.autosave = autosave
        self.ipc_wait = ipc_wait
        self.rt_priority = None if rt_priority is None else sched.check_priority(rt_priority)
        self._realtime = False
        self._ipc = None
        self._saved: dict | None = None
        self._autosaver: threading.Thread | None = None
        self.state = "unconfigured"
        self.restored: list[str] = []
        self.restore_refused: list[tuple[str, str]] = []
        self.recoveries = 0
        self.bad_blocks = 0
        self._halted = False      # an overrun under the halt policy stopped the cycle
        self.recording: Path | None = None
        #: whether the recording drops blocks rather than stall the cycle
        self.daq_realtime = False
        self._stop = threading.Event()
        self._session = None
        self._server = None
        self._writer = None
        self._daq_handle = None
        self._tp_handle = None
        self._tp_names: frozenset = frozenset()
        self._entities: list = []
        self._exc: dict[int, tuple[Excitation, str | None, str]] = {}
        self._exc_ids = 0
        self.runner: Runner | None = None
        self.source: RunnerSource | None = None
        self._start_cycle: int | None = None

    # ------------------------------------------------------------ lifecycle

    def configure(self) -> None:
        """Open everything; serve channels; restore settings; open the recording."""
        m = self.model
        self._session = zenoh.open(self.zenoh_config)
        start = None
        if self.clock != "adc" or self.cards == "loopback":
            # the first block a little ahead of now, so that the timer clock starts on time
            first = int(math.ceil((gps_now() + START_LEAD) * m.rate))
            start = first + (-first) % m.block
        self._start_cycle = start
        driver = self._driver(start)
        rx = [p.params["ipc"] for p in m.parts.values() if p.type == "ipc_rx"]
        if rx or any(p.type == "ipc_tx" for p in m.parts.values()):
            from drivers.zenoh_ipc import ZenohIpc

            self._ipc = ZenohIpc(self._session, m.ifo, receive=rx, wait=self.ipc_wait or 0.0)
        self.runner = Runner(m, driver, clock=CLOCKS[self.clock], start_cycle=start,
                             ipc=self._ipc)
        self.source = RunnerSource(self.runner)
        self._restore()
        key = lambda leaf: wire.model_key(m.ifo, m.name, leaf)  # noqa: E731
        s = self._session
        self._entities = [
            s.declare_queryable(key("daemon/status"), self._on_status),
            s.declare_queryable(key("daemon/settings"), self._on_settings),
            s.declare_queryable(key("awg"), self._on_awg),
            s.liveliness().declare_subscriber(key("awg/clients/*"), self._on_awg_client),
        ]
        self._server = ChannelServer(self.source, s, m.ifo, m.name)
        if self.autosave > 0:
            self._autosaver = threading.Thread(target=self._autosave_loop, daemon=True,
                                               name=f"{m.name}-autosave")
            self._autosaver.start()
        self.state = "configured"
        log.info("%s configured: %d channels, clock %s, cards %s", m.name,
                 len(list(self.runner.channels_table)), self.clock, self.cards)

    def _driver(self, start):
        driver = self._cards(start)
        if self.record_adc is None:
            return driver
        from drivers.replay import RecordingCards

        m = self.model
        return RecordingCards(driver, self.record_adc, m.ifo, self.card_host, m.block * m.oversample)

    def _cards(self, start):
        m = self.model
        if self.cards == "replay":
            from drivers.replay import ReplayCards

            return ReplayCards(self.replay)
        if self.cards == "loopback":
            from drivers.loopback import LoopbackDriver

            adc = [CardSpec("adc", c.card, c.model, c.channels, c.bits, m.card_rate) for c in m.adc]
            dac = [CardSpec("dac", c.card, c.model, c.channels, c.bits, m.card_rate) for c in m.dac]
            loop = {(d.card, k): (d.card, k) for d in m.dac for a in m.adc
                    if a.card == d.card for k in range(min(d.channels, a.channels))}
            return LoopbackDriver(adc, dac, m.block * m.oversample,
                                  start_cycle=(start or 0) * m.oversample, loop=loop)
        from drivers.zenoh_cards import ZenohCards

        return ZenohCards(self._session, m.ifo, self.card_host, info_timeout=CARD_WAIT)

    def _restore(self) -> None:
        if not (self.restore and self.settings_file.is_file()):
            return
        saved = snap.read(self.settings_file)
        for name, value in saved.loadable().items():
            try:
                self.runner.put(name, value)
                self.restored.append(name)
            except ValueError as exc:  # a channel renamed or a range changed since the save
                self.restore_refused.append((name, str(exc)))
                log.warning("%s: not restored: %s", self.settings_file, exc)
        log.info("%s: restored %d settings from %s", self.model.name, len(self.restored),
                 self.settings_file)

    def _open_recording(self) -> None:
        """Record the DAQ list from a separate process (:class:`rts.daq.DaqRecorder`).

        The cycle thread only copies each block into shared memory. In real
        time (the timer clock, or cards paced by a wall clock) a recorder that
        falls behind by its whole ring loses blocks rather than stalling the
        cycle: each is counted (``FEC-<dcuid>_DAQ_DROPPED``, the status's
        ``daq_dropped``) and raises STATE_WORD's DAQ bit. Lock-step and
        free-running clocks wait for it instead, so that nothing is lost
        and the recording is the same on every run.
        """
        if self.record_target is None:
            return
        from rts.daq import DaqRecorder

        chans = self.runner.daq_channels()
        if not chans:
            log.warning("%s: --record given but the model has no DAQ list", self.model.name)
            return
        target = Path(self.record_target)
        if target.is_dir():
            target = target / f"{self.model.name}_{int(gps_now())}.mcap"
        m = self.model
        self.daq_realtime = self.clock == "timer" or bool(getattr(self.runner.driver, "paced", False))
        self._writer = DaqRecorder(target, chans, m.rate, metadata={
            "model": m.name, "ifo": m.ifo, "dcuid": m.dcuid, "host": os.uname().nodename},
            on_full="drop" if self.daq_realtime else "wait")
        self._daq_handle = self.runner.add_daq_sink(self._writer)
        self.recording = target
        log.info("%s: recording %d DAQ channels to %s (%s)", m.name, len(chans), target,
                 "real time: a recorder behind drops blocks, counted" if self.daq_realtime
                 else "lossless: the cycle waits for the recorder")

    def activate(self) -> None:
        """Check the cards, open the DAQ recording and let blocks flow."""
        self.runner.start()
        self._open_recording()   # after the cards are known: are they paced in real time?
        info = getattr(self.runner.driver, "info", None) or {}
        if self._ipc is not None and self.ipc_wait is None and info.get("clock") == "lockstep":
            self._ipc.wait = 1.0
        if self.rt_priority is not None:
            # every thread, the readbacks' too: a thread left ordinary would be preempted
            # by the other daemons while holding the GIL, and the cycle would wait for it
            sched.realtime(self.rt_priority)
            self._realtime = True
            log.info("%s: threads under SCHED_FIFO, priority %d (the DAQ recorder's not)",
                     self.model.name, self.rt_priority)
        self.state = "active"
        log.info("%s active", self.model.name)

    def stop(self) -> None:
        """Ask :meth:`run` to return (safe from a signal handler)."""
        self._stop.set()

    def run(self) -> None:
        """Run blocks until :meth:`stop`."""
        # Zenoh's callback threads and the readbacks share the interpreter with the cycle
        # loop: hand the GIL back within 0.2 ms rather than Python's default 5 ms
        sys.setswitchinterval(SWITCH_INTERVAL)
        # what exists now lives as long as the daemon: keep the cyclic collector's
        # full passes (milliseconds over a model's objects) off the cycle thread
        gc.freeze()
        r = self.runner
        period = r.n / r.rate
        # timer clock: block k is due when GPS reaches its first cycle, as with a timing
        # system, so that timer-clocked daemons agree on the cycle (IPC, TIME_DIAG)
        pacer = None
        if self.clock == "timer":
            pacer = Pacer(period, time.perf_counter() + (self._start_cycle / r.rate - gps_now()))
        self._halted = False
        if pacer is None and hasattr(r.driver, "deliver_to"):
            self._run_delivered()
            return
        while not self._stop.is_set():
            if self._halted:
                self._stop.wait(0.1)
                continue
            if pacer is not None:
                pacer.wait()
            # wait for the cards outside the lock, so that requests are answered meanwhile
            t_wait = time.perf_counter()
            try:
                blocks = r.driver.read_adc(ADC_TIMEOUT)
            except AdcTimeout:
                blocks = None
            except EOFError as exc:  # a replay's last set has run
                log.info("%s: %s", self.model.name, exc)
                self.state = "finished"
                return
            except BadBlock as exc:
                self.bad_blocks += 1
                log.warning("%s: block dropped: %s", self.model.name, exc)
                continue
            # on a timeout the runner waits once more itself and flags the ADC bit
            self._block(blocks, time.perf_counter() - t_wait,
                        None if pacer is None else pacer.deadline)

    def _run_delivered(self) -> None:
        """The ADC clock over Zenoh: each block runs on the thread that assembled its set.

        Handing every set to this thread instead would wake it once per
        block, and on a small machine a wake-up costs tens of microseconds
        and leaves the code after it running cold. This thread only watches
        for the ADC timeout (ticks of :data:`ADC_TICK`): no set for
        ``ADC_TIMEOUT``, or the card host's liveliness token gone, and the
        ADC is declared lost until the next set. An unexpected error in a
        block stops the daemon and is raised here, as the reading loop of
        :meth:`run` raises it.
        """
        r = self.runner
        last = [time.perf_counter()]      # when the last block ended (or the ADC was declared lost)
        gone: list[str] = []
        failed: list[BaseException] = []

        def on_set(blocks) -> bool:
            if self._stop.is_set() or self._halted:
                return False      # not run: not recorded either (--record-adc)
            try:
                self._block(blocks, time.perf_counter() - last[0])
            except Exception as exc:  # raised from run() below, as the reading loop would
                failed.append(exc)
                self._stop.set()
            last[0] = time.perf_counter()
            return True

        r.driver.deliver_to(on_set, gone.append)
        try:
            while not self._stop.wait(ADC_TICK):
                if self._halted or not (gone or time.perf_counter() - last[0] > ADC_TIMEOUT):
                    continue
                with self.source.lock:
                    if not gone and time.perf_counter() - last[0] <= ADC_TIMEOUT:
                        continue      # a set came meanwhile
                    why = gone.pop() if gone else (
                        f"no complete ADC set from card host {self.card_host} within "
                        f"{ADC_TIMEOUT * 1e3:.0f} ms")
                    gone.clear()
                    r.driver.resync(why)
                    r.adc_lost()
                    self.source.block_done.notify_all()
                    last[0] = time.perf_counter()
                self._note_lost()
        finally:
            r.driver.deliver_to(None)
        if failed:
            raise failed[0]

    def _block(self, blocks, wait_s: float, deadline: float | None = None) -> None:
        """Run one block under the channel lock (``blocks`` None: read them, or time out)."""
        r = self.runner
        try:
            with self.source.lock:
                ok = (r.step(deadline=deadline) if blocks is None
                      else r.step(blocks, wait_s, deadline=deadline))
                self._after_block()
                self.source.block_done.notify_all()
        except BadBlock as exc:
            self.bad_blocks += 1
            log.warning("%s: block dropped: %s", self.model.name, exc)
            return
        except OverrunHalt as exc:
            log.error("%s", exc)
            self.state = "error"
            self._halted = True
            return
        if not ok:
            self._note_lost()
        elif self.state == "error":
            self.recoveries += 1
            self.state = "active"
            log.info("%s recovered: ADC blocks flow again", self.model.name)

    def _note_lost(self) -> None:
        if self.state == "active":
            self.state = "error"
            log.error("%s: no ADC block within 100 ms: ADC bit set, DAC held, channels "
                      "still served", self.model.name)

    def _after_block(self) -> None:
        """Between blocks: follow the test points somebody streams."""
        wanted = self._server.wanted_testpoints
        if wanted == self._tp_names:
            return
        r = self.runner
        if self._tp_handle is not None:
            r.remove_sink(self._tp_handle)
            self._tp_handle = None
        self._tp_names = wanted
        if wanted:
            names = sorted(wanted)
            self._tp_handle = r.add_sink(names, _TestpointFeed(self._server, names, r.rate))

    def shutdown(self) -> None:
        """Finish the recording, save the settings, withdraw and close everything."""
        r = self.runner
        errors = []
        if r is not None and self.source is not None:
            with self.source.lock:
                for exc, _, _ in self._exc.values():
                    exc.stop(r.cycle or 0)
                self._exc.clear()
                if self._daq_handle is not None:
                    r.remove_sink(self._daq_handle)
        if self._writer is not None:
            try:
                self._writer.close()
                log.info("%s: recording %s closed%s", self.model.name, self.recording,
                         f" ({self._writer.overflows} blocks dropped while the recorder was "
                         "behind)" if self._writer.overflows else "")
            except Exception as exc:  # keep shutting down; the file is salvageable
                errors.append(f"closing the recording {self.recording}: {exc}")
        self._stop.set()
        if self._autosaver is not None:
            self._autosaver.join(10)
        if self.source is not None and self.state != "unconfigured":
            try:
                self._save("at shutdown")
                log.info("%s: settings saved to %s", self.model.name, self.settings_file)
            except OSError as exc:
                errors.append(f"saving settings to {self.settings_file}: {exc}")
        if self._server is not None:
            self._server.close()
        undeclare_all(self._entities)
        self._entities = []
        if r is not None:
            r.close()
        if self._ipc is not None:
            self._ipc.close()
        if self._session is not None:
            self._session.close()
            self._session = None
        self.state = "finalized"
        for e in errors:
            log.error("%s: %s", self.model.name, e)

    def _save(self, when: str) -> None:
        values = self.source.settings()
        snap.write(self.settings_file, values, comments=f"settings of {self.model.name} {when}")
        self._saved = values

    def _autosave_loop(self) -> None:
        self._saved = self.source.settings()  # as restored: nothing to save yet
        while not self._stop.wait(self.autosave):
            try:
                if self.source.settings() != self._saved:
                    self._save("(autosave)")
                    log.info("%s: settings changed, saved to %s", self.model.name,
                             self.settings_file)
            except OSError as exc:  # a full disk must not stop the model
                log.error("%s: autosave to %s failed: %s", self.model.name, self.settings_file, exc)

    # ------------------------------------------------------------ services

    def status(self) -> dict:
        """What ``daemon/status`` answers."""
        r = self.runner
        return {
            "state": self.state, "model": self.model.name, "ifo": self.model.ifo,
            "prefix": self.model.prefix, "clock": self.clock, "cards": self.cards,
            "rate": self.model.rate, "block": self.model.block,
            "cycle": None if r is None else r.cycle,
            "gps_ns": None if self.source is None else self.source.gps_ns,
            "recording": str(self.recording) if self.recording else None,
            "daq_dropped": 0 if r is None else r.diag.daq_dropped,
            "settings_file": str(self.settings_file), "restored": len(self.restored),
            "recoveries": self.recoveries, "bad_blocks": self.bad_blocks,
            "excitations": len(self._exc), "pid": os.getpid(),
            "rt_priority": self.rt_priority if self._realtime else None,
        }

    def _reply(self, query, obj) -> None:
        query.reply(query.key_expr, wire.encode_json(obj))

    def _refuse(self, query, reason: str) -> None:
        query.reply_err(wire.encode_json({"error": reason}))

    def _on_status(self, query) -> None:
        self._reply(query, self.status())

    def _on_settings(self, query) -> None:
        try:
            values = self.source.settings()
        except Exception as exc:
            return self._refuse(query, str(exc))
        self._reply(query, {"values": values, "gps_ns": self.source.gps_ns})

    def _on_awg(self, query) -> None:
        req = request(query, "excitation request")
        if req is None:
            return
        op = req.get("op")
        try:
            if op == "start":
                return self._reply(query, self._exc_start(req))
            if op == "stop":
                return self._reply(query, self._exc_stop(req.get("id"), req.get("client")))
            if op == "list":
                with self.source.lock:
                    return self._reply(query, {"excitations": [
                        {"id": i, "channel": ch, "client": c, "waveform": e.waveform}
                        for i, (e, c, ch) in self._exc.items()]})
        except (KeyError, TypeError, ValueError) as exc:
            return self._refuse(query, str(exc.args[0] if isinstance(exc, KeyError) else exc))
        self._refuse(query, f"excitation request 'op' {op!r}: expected 'start', 'stop' or 'list'")

    def _exc_start(self, req: dict) -> dict:
        channel = req.get("channel")
        if not isinstance(channel, str):
            raise ValueError("excitation request needs 'channel': a filter module's _EXC")
        unknown = [k for k in req if k not in (*EXC_PARAMS, "op", "channel", "client", "v")]
        if unknown:
            raise ValueError(f"excitation parameter {unknown[0]!r} unknown (expected "
                             f"{', '.join(EXC_PARAMS)})")
        params = {k: req[k] for k in EXC_PARAMS if k in req}
        if not isinstance(params.get("waveform"), str):
            raise ValueError(f"excitation request needs 'waveform': one of {', '.join(WAVEFORMS)}")
        exc = Excitation(**params)
        with self.source.lock:
            c0 = self.runner.excite(channel, exc)
            self._exc_ids += 1
            self._exc[self._exc_ids] = (exc, req.get("client"), channel)
            self._reap_excitations()
            return {"id": self._exc_ids, "start_cycle": int(c0), "rate": self.runner.rate,
                    "end_cycle": exc._state.get("c_end")}

    def _exc_stop(self, ident=None, client=None) -> dict:
        with self.source.lock:
            cycle = self.runner.cycle or 0
            stopped = [i for i, (_, c, _) in self._exc.items()
                       if (ident is not None and i == ident) or (client is not None and c == client)]
            ends = []
            for i in stopped:
                exc = self._exc.pop(i)[0]
                exc.stop(cycle)
                ends.append(exc._state["c_end"])
            self._reap_excitations()
            return {"stopped": stopped, "end_cycle": max(ends) if ends else cycle}

    def _reap_excitations(self) -> None:
        now = self.runner.cycle or 0
        for i in [i for i, (e, _, _) in self._exc.items() if e.finished(now)]:
            del self._exc[i]

    def _on_awg_client(self, sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            client = str(sample.key_expr).rsplit("/", 1)[-1]
            stopped = self._exc_stop(client=client)["stopped"]
            if stopped:
                log.info("%s: excitation client %s gone: ramping out %s", self.model.name,
                         client, stopped)
