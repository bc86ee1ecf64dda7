"""The runner: a compiled model clocked block by block, as a LIGO front end runs.

One :class:`Runner` owns a compiled model and a card driver. Each block it
takes one ADC block per card (decimating to the model rate when the cards run
faster), adds the excitations, runs the kernel, hands back one DAC block per
card (upsampled), and passes the test points it was asked for to their sinks
(the DAQ writer among them). Python runs only between blocks.

Clocks (``clock=``):

``"driver"``
    The IOP's way: the ADC is the clock. ``read_adc`` blocks until the cards'
    next block; the block must be done before the following one is due
    (arrival + block period), or it is an overrun. A driver that says its
    blocks are not paced by a wall clock (``paced = False``) sets no deadline.
``"timer"``
    A virtual IOP: the runner keeps absolute deadlines ``t0 + k * T`` on the
    monotonic clock, sleeps until shortly before each and spins the rest
    (never under SCHED_FIFO: the kernel's real-time throttling would stall
    a spinning process for 50 ms every second). A block that ends after the
    next deadline is an overrun; late cycles are neither skipped nor rerun.
``"free"``
    As fast as the driver delivers: no deadlines, no overruns.

Settings written with :meth:`Runner.put` take effect at a cycle: the next
block's first by default, or the one asked for. The runner cuts a block at
every such cycle and at every 16 Hz boundary (where the readbacks are
refreshed), so the outputs depend on the cycle a setting is applied at and
never on the block size.
"""

from __future__ import annotations

import copy
import gc
import heapq
import itertools
import os
import threading
import time
from dataclasses import dataclass

import numpy as np

from drivers.base import AdcBlock, AdcTimeout, BadBlock, DacBlock
from filters.jit import compile_for
from filters.kernel import ModuleBank
from rts import diagnostics as D
from rts import kernel as K
from rts.channels import ChannelError, ChannelTable
from rts.compiler import Program, compile_model, load_foton
from rts.excitation import Excitation
from rts.gps import gps_now, gps_ns
from rts.iop import Decimator, Upsampler
from rts.model import Model, load
from rts.parts.ipc import sync_words

CLOCKS = ("driver", "timer", "free")
#: How long before a timer deadline the runner stops sleeping and spins (s).
SPIN_MARGIN = 200e-6
#: ADC timeout, as the RCG's (a user model gives up after 100 ms).
ADC_TIMEOUT = 0.1


class OverrunHalt(RuntimeError):
    """A block overran its deadline and the model's overrun policy is ``halt``."""


@dataclass
class _Sink:
    names: list
    columns: np.ndarray
    sink: object


class Runner:
    """Run a model against a card driver.

    Parameters
    ----------
    model : Model, str or pathlib.Path
        A validated model or a model file.
    driver : drivers.base.CardDriver
        The cards.
    clock : {"driver", "timer", "free"}
    start_cycle : int, optional
        Model cycle of the first block for a model without ADC cards;
        otherwise the cards' cycle stamps set the model's cycle. Default: now,
        in GPS, rounded to a block.
    ipc : object, optional
        IPC transport with ``send`` and ``receive`` (see
        :class:`rts.parts.ipc.IpcHub`); required if the model has IPC parts.
    overrun : {"continue", "halt"}, optional
        Overrides the model file's policy.
    program : Program, optional
        An already compiled model (e.g. shared by a benchmark).
    """

    def __init__(self, model, driver, clock: str = "driver", start_cycle: int | None = None,
                 ipc=None, overrun: str | None = None, program: Program | None = None):
        if clock not in CLOCKS:
            raise ValueError(f"clock {clock!r} unknown (expected one of {', '.join(CLOCKS)})")
        if not isinstance(model, Model):
            model = load(model)
        self.model = model
        self.program = program or compile_model(model)
        self.driver = driver
        self.clock = clock
        self.overrun_policy = overrun or model.overrun
        if (self.program.ipc_tx or self.program.ipc_rx) and ipc is None:
            raise ValueError(f"model {model.name} has IPC parts: give the runner an IPC transport")
        self.ipc = ipc
        prog = self.program
        self.bank = prog.bank
        self.par = prog.par.copy()
        self.ist = prog.ist.copy()
        self.sig = np.zeros(max(1, prog.nsig))
        self.rate = model.rate
        self.n = model.block
        self.diag = D.Diagnostics(self.rate, prog.adc_columns, prog.dac_columns)
        n = self.n
        self._adc = np.zeros((n, max(1, len(prog.adc_columns))))
        self._exc = np.zeros((n, max(1, len(prog.filters))))
        self._dac = np.zeros((n, max(1, len(prog.dac_columns))))
        self._ipc_in = np.zeros((n, max(1, len(prog.ipc_rx))))
        self._ipc_ok = np.zeros((n, max(1, len(prog.ipc_rx))), dtype=np.uint8)
        self._ipc_out = np.zeros((n, max(1, len(prog.ipc_tx))))
        self._adc_col = {c.card: prog.adc_offset(c.card) for c in model.adc}
        self._dac_col = {c.card: prog.dac_offset(c.card) for c in model.dac}
        self._decim = [Decimator(model.oversample, c.channels, c.bits) for c in model.adc]
        self._upsmp = [Upsampler(model.oversample, c.channels, c.bits) for c in model.dac]
        self._dac_counts = [np.zeros((n * model.oversample, c.channels), dtype=np.int32)
                            for c in model.dac]
        self._plan_cards()
        self._stamp_ns = 0      # GPS time of the block in progress, ns
        self._ipc_rx_state = np.array([prog.parts[p.name].s for p in model.parts.values()
                                       if p.type == "ipc_rx"], dtype=np.int64)
        self._ipc_delay = [p.params["delay"] or self.n for p in model.parts.values()
                           if p.type == "ipc_rx"]
        self._ipc_err_mark = np.zeros(len(prog.ipc_rx), dtype=np.int64)
        self.ipc_errors_last_second = np.zeros(len(prog.ipc_rx), dtype=np.int64)
        self._dackills = [prog.parts[p.name].s for p in model.parts.values()
                          if p.type == "dackill"]
        self._excitations: dict[int, list[Excitation]] = {}
        self._unbound: list[Excitation] = []
        self._queue: list = []
        self._lock = threading.Lock()   # put() may come from a server's threads
        self._stop = False
        self._in_block = False
        self._seq = itertools.count()
        self._sinks: dict[int, _Sink] = {}
        self._sink_ids = itertools.count(1)
        self._tp_src = np.zeros((0, 2), dtype=np.int64)
        self._tp = np.zeros((n, 0))
        self._pack_kernel_args()
        self.cycle = None if start_cycle is None else int(start_cycle)
        #: Odd while settings are being applied, and two more after every batch: a
        #: reader on another thread that sees the same even number before and after
        #: reading the settings read a consistent set, without holding up a block.
        self.settings_version = 0
        #: times the cards' cycle stamp was not the one expected (cycle adopted)
        self.resyncs = 0
        self._foton_stamp = self._stamp()
        self._foton_now = self._foton_stamp
        #: the front end's message line (coefficient loads)
        self.message = ""
        self._exc_cols = set()
        self._adc_lost = False
        self.channels_table = ChannelTable(self)
        self.snapshot = {}
        self._take_snapshot()
        self.lateness: list[float] = []
        self._deadline = None   # when the block in progress must end (None: no deadline)
        self._last_arrival = None
        self.diag.fe_status = D.FE_INACTIVE
        self._configured = False

    # ------------------------------------------------------------------ lifecycle
    def start(self):
        """Configure and activate the driver (checks the cards against the model).

        The block's compiled code is compiled (or loaded from numba's cache)
        here, before the first block, as a front end's code is built before
        its cycle starts.
        """
        adc_specs, dac_specs = self.driver.configure()
        self._check_cards("adc", self.model.adc, adc_specs)
        self._check_cards("dac", self.model.dac, dac_specs)
        fraction = {s.index: s.fraction_bits for s in adc_specs}
        self._decim = [Decimator(self.model.oversample, c.channels, c.bits, fraction[c.card])
                       for c in self.model.adc]
        self._plan_cards()
        self._warm_up(adc_specs)
        self.driver.activate()
        self.diag.dac_found()
        self._configured = True
        self.diag.fe_status = D.FE_ACTIVE

    def _warm_up(self, adc_specs):
        """Compile the block's compiled calls for the arguments they will get; run nothing.

        Otherwise the first block compiles them: on a cold numba cache for
        tens of seconds, on a daemon's Zenoh thread and under SCHED_FIFO,
        while its peers time out. The ADC counts are typed as the Zenoh and
        in-process drivers deliver them (int32, C order, the card's width);
        a driver that delivers another type compiles at its first block.
        """
        width = {s.index: s.channels for s in adc_specs}
        rows = self.n * self.model.oversample
        for card, nch, col, dec in self._adc_plan:
            counts = np.zeros((rows, width[card]), np.int32)
            dec.warm_up(counts[:, :nch], self._adc[:, col:col + nch])
        for _, values, _, up, out in self._dac_plan:
            up.warm_up(values, out)
        compile_for(K.run_packed, self.kernel_args.table, 0, 0, self.n)

    def close(self):
        """Deactivate and close the driver; flush nothing is left pending."""
        if self._configured:
            self.driver.deactivate()
            self._configured = False
        self.driver.close()
        if self.diag.fe_status != D.FE_HALTED:
            self.diag.fe_status = D.FE_INACTIVE

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def _plan_cards(self):
        """Per card, what a block needs: number, channels, first column, converter."""
        m = self.model
        self._adc_cards = [c.card for c in m.adc]
        self._adc_plan = [(c.card, c.channels, self._adc_col[c.card], dec)
                          for c, dec in zip(m.adc, self._decim)]
        self._dac_plan = []
        for c, up, out in zip(m.dac, self._upsmp, self._dac_counts):
            col = self._dac_col[c.card]
            self._dac_plan.append((c.card, self._dac[:, col:col + c.channels], col, up, out))

    def _check_cards(self, kind, declared, specs):
        by_index = {s.index: s for s in specs}
        for c in declared:
            s = by_index.get(c.card)
            if s is None:
                raise ValueError(f"model {self.model.name}: {kind.upper()}{c.card} declared but "
                                 f"the driver has no such card")
            if s.channels < c.channels:
                raise ValueError(f"model {self.model.name}: {kind.upper()}{c.card} declared with "
                                 f"{c.channels} channels, the card has {s.channels}")
            if s.rate != self.model.card_rate:
                raise ValueError(f"model {self.model.name}: {kind.upper()}{c.card} runs at "
                                 f"{s.rate} Hz, the model expects card_rate {self.model.card_rate}")

    # ------------------------------------------------------------------ channels
    def channels(self, pattern: str = "*") -> list[dict]:
        """Channels matching a glob: dicts of name, type, readonly, units, rate, doc."""
        return [c.info() for c in self.channels_table.match(pattern)]

    def get(self, name: str):
        """Current value of a channel (readbacks as of the last 16 Hz boundary)."""
        return self.channels_table[name].read()

    def put(self, name: str, value, cycle: int | None = None) -> int:
        """Write a channel; returns the model cycle at which the value takes effect.

        Parameters
        ----------
        name : str
            Full channel name.
        value : int or float
        cycle : int, optional
            Apply at this model cycle (not before the next block); default:
            at the start of the next block.

        Raises
        ------
        ChannelError
            Unknown channel, read-only record, wrong type, NaN or out of
            range, or a cycle already past; nothing changes.
        """
        ch = self.channels_table[name]
        if ch.readonly:
            reason = "a test point" if ch.testpoint else "read-only"
            raise ChannelError(f"{name}: refused: {reason}")
        v = ch.validate(value)
        if self.diag.blocks == 0 and not self._in_block and cycle is None:
            # nothing has run: the value is a start-up setting (a restored
            # snapshot, say), applied now and shown by the readbacks at once
            with self._lock:
                self.settings_version += 1
                ch.apply(v)
                self.settings_version += 1
                self._take_snapshot()
            return self.cycle if self.cycle is not None else 0
        now = self.cycle if self.cycle is not None else 0
        if self._in_block:          # written from another thread while a block runs
            now += self.n
        at = now if cycle is None else int(cycle)
        if at < now:
            raise ChannelError(f"{name}: refused: cycle {at} is past (next cycle {now})")
        with self._lock:
            heapq.heappush(self._queue, (at, next(self._seq), ch.apply, v))
        return at

    # ------------------------------------------------------------------ excitations
    def excite(self, module: str, exc: Excitation) -> int:
        """Start an excitation at a filter module's EXC; returns its first cycle.

        ``module`` is the module's name or its ``_EXC`` channel. An
        excitation without a start time begins with the next block (None is
        returned when no block has run yet).
        """
        m = self._module(module)
        if self.cycle is None:
            self._unbound.append(exc)
        else:
            exc.bind(self.rate, self.cycle)
        self._excitations.setdefault(m, []).append(exc)
        return exc._state.get("c0")

    def _bind_excitations(self, c0):
        """Excitations started before the first block begin with it."""
        for e in self._unbound:
            e.bind(self.rate, c0)
        self._unbound = []

    def stop_excitation(self, module: str) -> None:
        """Ramp out every excitation of a module (over each one's ``ramp_out``)."""
        m = self._module(module)
        for e in list(self._excitations.get(m, [])):
            if e in self._unbound:
                self._unbound.remove(e)
                self._excitations[m].remove(e)
            else:
                e.stop(self.cycle)

    def _module(self, module):
        name = module
        pre = self.model.prefix
        if name.startswith(pre):
            name = name[len(pre):]
        if name.endswith("_EXC"):
            name = name[:-4]
        try:
            return self.program.filters[name]
        except KeyError:
            raise ChannelError(f"{module}: no filter module of that name in model "
                               f"{self.model.name}") from None

    # ------------------------------------------------------------------ test points and DAQ
    def add_sink(self, names, sink) -> int:
        """Hand the per-cycle samples of channels ``names`` to ``sink`` after every block.

        ``sink.write_block(cycle, gps_ns, data)`` receives the block's first
        model cycle, its GPS time in ns and a float64 array (len(names), n).
        Returns a handle for :meth:`remove_sink`.
        """
        names = list(names)
        srcs = []
        for nm in names:
            ch = self.channels_table[nm]
            if ch.testpoint is None:
                raise ChannelError(f"{nm}: not a test point (no per-cycle samples)")
            srcs.append(ch.testpoint)
        h = next(self._sink_ids)
        self._sinks[h] = _Sink(names, np.zeros(0, dtype=np.int64), sink)
        self._rebuild_testpoints(extra={h: srcs})
        return h

    def remove_sink(self, handle: int) -> None:
        """Stop feeding a sink."""
        self._sinks.pop(handle, None)
        self._rebuild_testpoints()

    def _rebuild_testpoints(self, extra=None):
        srcs, index = [], {}
        for h, s in self._sinks.items():
            wanted = extra[h] if extra and h in extra else [
                self.channels_table[nm].testpoint for nm in s.names]
            cols = []
            for src in wanted:
                if src not in index:
                    index[src] = len(srcs)
                    srcs.append(src)
                cols.append(index[src])
            s.columns = np.array(cols, dtype=np.int64)
        self._tp_src = np.array(srcs, dtype=np.int64).reshape(-1, 2)
        self._tp = np.zeros((self.n, len(srcs)))
        self._pack_kernel_args()

    def _pack_kernel_args(self):
        """The kernel's arrays packed for one-argument calls; again whenever one is replaced."""
        p = self.program
        #: the arguments of every kernel call (:class:`rts.kernel.KernelArgs`)
        self.kernel_args = K.KernelArgs(p.ops, p.ndelay, p.idx, self.par, self.ist, self.sig,
                                        self.bank.state, self.rate, self._adc, self._exc,
                                        self._ipc_in, self._ipc_ok, self._ipc_out, self._dac,
                                        self._tp_src, self._tp)

    def daq_channels(self) -> list[dict]:
        """The model's DAQ list as the DAQ writer takes it: name (``..._DQ``), rate, dtype."""
        pre = self.model.prefix
        return [{"name": f"{pre}{d.name}_DQ", "rate": d.rate, "dtype": d.type}
                for d in self.model.daq]

    def add_daq_sink(self, sink) -> int:
        """Feed the model's DAQ list (at the model rate, in list order) to a DAQ writer."""
        pre = self.model.prefix
        return self.add_sink([pre + d.name for d in self.model.daq], sink)

    # ------------------------------------------------------------------ one block
    def step(self, adc_blocks: list[AdcBlock] | None = None, wait_s: float = 0.0,
             deadline: float | None = None) -> bool:
        """Run one block.

        Parameters
        ----------
        adc_blocks : list of AdcBlock, optional
            The cards' blocks; read from the driver when omitted.
        wait_s : float
            Time spent waiting for them (for ADC_WAIT).
        deadline : float, optional
            When the block must end, s on the :func:`time.perf_counter`
            clock (a :class:`Pacer`'s ``deadline``); ending later is an
            overrun. By default the driver clock's own: the blocks' arrival
            plus one block period when the driver is paced by a wall clock,
            none otherwise (and none for the timer and free clocks).

        Returns
        -------
        bool
            False if no ADC block came within the timeout (ADC bit set, DAC
            not written), True otherwise.
        """
        t_wait = time.perf_counter()
        if adc_blocks is None:
            try:
                adc_blocks = self.driver.read_adc(ADC_TIMEOUT)
            except AdcTimeout:
                self.adc_lost()
                return False
            wait_s = time.perf_counter() - t_wait
        t_start = time.perf_counter()
        self._deadline = deadline
        self._in_block = True
        try:
            self._block(adc_blocks, t_start)
        finally:
            self._in_block = False
        t_end = time.perf_counter()
        deadline = self._deadline
        overrun = deadline is not None and t_end > deadline
        self.diag.block(self.n, t_end - t_start, wait_s, overrun)
        if overrun and self.overrun_policy == "halt":
            self.diag.fe_status = D.FE_HALTED
            raise OverrunHalt(f"model {self.model.name}: block at cycle {self.cycle - self.n} "
                              f"ended {(t_end - deadline) * 1e6:.0f} us after its deadline "
                              "(overrun policy: halt)")
        return True

    def _block(self, adc_blocks, t_start):
        """Everything one block does, from the ADC blocks to the sinks."""
        if self._adc_lost:
            self._adc_lost = False
            self.diag.fe_status = D.FE_ACTIVE
            self.diag.standing(self.diag._standing & ~D.STATE_ADC)
        self._hold_check(t_start)
        self._ingest_adc(adc_blocks)
        c0 = self.cycle
        n = self.n
        self._stamp_ns = gps_ns(c0, self.rate)
        self._bind_excitations(c0)
        self._excite(c0, n)
        self._ipc_receive(c0, n)
        self._run_segments(c0, n)
        self._account_adc_overflows()
        self._write_dac(c0)
        self._ipc_send(c0, n)
        self._feed_sinks(c0, n)
        self.cycle = c0 + n
        self._after_block(c0, n)
        if self.diag.blocks == 0:
            # a front end just started shows its (restored) settings at once
            self._take_snapshot()

    def adc_lost(self) -> None:
        """Declare the ADC lost without waiting, as a read that timed out does.

        For a caller that is handed its ADC sets rather than reading them
        (``drivers.zenoh_cards.ZenohCards.deliver_to``) and saw none within
        the ADC timeout: the ADC bit of STATE_WORD, FE_STATUS and DIAG_WORD's
        timeout bit are set, the DAC cards count a missed block, and the next
        block clears it all.
        """
        self._adc_lost = True
        self.diag.dac_missed(stopped=True)      # no block for the DAC cards either
        self.diag.fe_status = D.FE_ADC_TIMEOUT
        self.diag.diag(D.DIAG_ADC_TIMEOUT)
        self.diag.flag(D.STATE_ADC)
        self.diag.standing(self.diag._standing | D.STATE_ADC)

    def _hold_check(self, t):
        """ADC hold time and the driver clock's deadline.

        Driver clock: blocks arriving more than 10 % off the block period set
        DIAG_WORD's hold bit, and a block must end one period after it
        arrived (unless the caller gave a deadline). A driver whose blocks are
        not paced by a wall clock (``driver.paced`` false: loopback,
        in-process, lock-step) sets neither.
        """
        if self.clock != "driver" or not getattr(self.driver, "paced", True):
            return
        period = self.n / self.rate
        if self._last_arrival is not None and abs((t - self._last_arrival) - period) > 0.1 * period:
            self.diag.diag(D.DIAG_ADC_HOLD)
        self._last_arrival = t
        if self._deadline is None:
            self._deadline = t + period

    def _ingest_adc(self, blocks):
        model = self.model
        ratio = model.oversample
        rows = self.n * ratio
        if [b.card for b in blocks] != self._adc_cards:    # not in the model's card order
            by_card = {b.card: b for b in blocks}
            blocks = [by_card.get(card) for card in self._adc_cards]
        first = None
        self._adc_over = []
        for (card, nch, col, dec), b in zip(self._adc_plan, blocks):
            if b is None:
                raise BadBlock(f"model {model.name}: no block from ADC{card}")
            counts = b.counts
            if not isinstance(counts, np.ndarray):
                counts = np.asarray(counts)
            if counts.ndim != 2 or counts.shape[0] != rows or counts.shape[1] < nch:
                raise BadBlock(f"model {model.name}: ADC{card} block of shape {counts.shape}, "
                               f"expected {(rows, nch)}")
            if first is None:
                first = b.cycle
            elif b.cycle != first:
                raise BadBlock(f"model {model.name}: ADC{card} block at card cycle {b.cycle}, "
                               f"ADC{model.adc[0].card} at {first}")
            over = dec.process(counts[:, :nch], self._adc[:, col:col + nch])
            if dec.total:
                self._adc_over.append((col, over.copy()))
        if first is not None:
            if first % ratio:
                raise BadBlock(f"model {model.name}: ADC block at card cycle {first}, not a "
                               f"multiple of the oversampling ratio {ratio}")
            if self.cycle is not None and first // ratio != self.cycle:
                self.resyncs += 1
            self.cycle = first // ratio
        elif self.cycle is None:
            now = int(gps_now() * self.rate)
            self.cycle = now - now % self.n

    def _account_adc_overflows(self):
        for col, over in self._adc_over:
            self.diag.adc_overflows(col, over)

    def _excite(self, c0, n):
        for m in self._exc_cols:
            self._exc[:, m] = 0.0
        self._exc_cols = set()
        for m, exs in list(self._excitations.items()):
            keep = []
            for e in exs:
                try:
                    if e.active(c0, n):
                        self._exc[:, m] += e.block(c0, n)
                        self._exc_cols.add(m)
                except ValueError:
                    self.diag.flag(D.STATE_AWG)
                    continue
                if not e.finished(c0 + n):
                    keep.append(e)
            if keep:
                self._excitations[m] = keep
            else:
                del self._excitations[m]

    def _ipc_receive(self, c0, n):
        prog = self.program
        for k, name in enumerate(prog.ipc_rx):
            first = c0 - self._ipc_delay[k]
            vals, syncs = self.ipc.receive(name, self.rate, first, n)
            self._ipc_in[:, k] = vals
            self._ipc_ok[:, k] = syncs == sync_words(first, n, self.rate)

    def _ipc_send(self, c0, n):
        for k, name in enumerate(self.program.ipc_tx):
            self.ipc.send(name, self.rate, c0, self._ipc_out[:, k].copy())

    def _run_segments(self, c0, n):
        epics = max(1, self.rate // 16)
        first16 = (-c0) % epics
        with self._lock:
            due = []
            while self._queue and self._queue[0][0] < c0 + n:
                due.append(heapq.heappop(self._queue))
        if first16 >= n and not due:
            cuts = (0, n)          # the common case: one kernel call
        else:
            cuts = {0, n}
            cuts.update(range(first16, n, epics))
            cuts.update(at - c0 for at, _, _, _ in due if at > c0)
            cuts = sorted(cuts)
        for i0, i1 in zip(cuts[:-1], cuts[1:]):
            cyc = c0 + i0
            if cyc % epics == 0:
                self._take_snapshot()
                self.diag.readback(cyc)
            if due and due[0][0] <= cyc:
                self.settings_version += 1
                while due and due[0][0] <= cyc:
                    _, _, apply, v = due.pop(0)
                    apply(v)
                self.settings_version += 1
            K.run_packed(self.kernel_args.table, c0, i0, i1)   # KernelArgs.run, one frame less

    def _take_snapshot(self):
        snap_bank = copy.copy(self.bank)
        snap_bank.mi = self.bank.mi.copy()
        snap_bank.mf = self.bank.mf.copy()
        self.snapshot = {"bank": snap_bank, "par": self.par.copy(), "ist": self.ist.copy(),
                         "sig": self.sig.copy()}
        standing = 0
        if any(self.ist[s] == K.DK_FAULT for s in self._dackills):
            standing |= D.STATE_DACKILL
        if self._excitations:
            standing |= D.STATE_EXC
        if self._foton_now != self._foton_stamp:
            standing |= D.STATE_CFC
        if self._adc_lost:
            standing |= D.STATE_ADC
        self.diag.standing(standing)

    def _write_dac(self, c0):
        blocks = []
        card_cycle = c0 * self.model.oversample
        stamp = self._stamp_ns
        for card, values, col, up, out in self._dac_plan:
            over = up.process(values, out)
            if up.total:
                self.diag.dac_overflows(col, over)
            blocks.append(DacBlock(card, card_cycle, stamp, out.copy()))
        try:
            self.driver.write_dac(blocks)
        except (OSError, ValueError, RuntimeError):
            self.diag.flag(D.STATE_DAC)
            self.diag.dac_missed()
            for k in range(len(self.diag.dac_cards)):
                self.diag.dac_fault(k, D.DAC_FIFO)
        else:
            self.diag.dac_written()

    def _feed_sinks(self, c0, n):
        if not self._sinks:
            return
        stamp = self._stamp_ns
        for s in self._sinks.values():
            try:
                s.sink.write_block(c0, stamp, self._tp[:, s.columns].T)
            except Exception:  # a failing or full recorder must never stop the model
                self.diag.sink_failed()

    def _after_block(self, c0, n):
        errs = None
        if len(self._ipc_rx_state):
            errs = self.ist[self._ipc_rx_state]
            if (errs > self._ipc_err_mark).any():
                self.diag.flag(D.STATE_IPC)
        if (c0 + n) // self.rate != c0 // self.rate or (c0 + n) % self.rate == 0:
            self._second(errs)

    def _second(self, errs):
        if errs is not None:
            self.ipc_errors_last_second[:] = errs - self._ipc_err_mark
            self._ipc_err_mark[:] = errs
        self._foton_now = self._stamp()
        self._dac_card_status()
        self.diag.second()

    def _dac_card_status(self):
        """Once a second: what the driver says of its DAC cards' FIFOs and watchdogs.

        A driver may offer ``dac_status()``: ``{card: {"fifo": bool,
        "watchdog": bool}}``, True meaning all is well, either key optional.
        Without a watchdog report, a card whose blocks stopped for an ADC
        timeout is taken to have tripped it (the AI chassis watchdog trips
        when the blocks stop for as long).
        """
        report = getattr(self.driver, "dac_status", None)
        status = report() if report is not None else {}
        for k, card in enumerate(self.diag.dac_cards):
            st = status.get(card, {})
            self.diag.dac_report(k, st.get("fifo"), st.get("watchdog"))

    def ipc_errors(self, k: int) -> int:
        """Total IPC errors of receiver ``k`` since start."""
        return int(self.ist[self._ipc_rx_state[k]])

    def read_coefficients(self):
        """Read the model's foton file again and check it (for LOAD_NEW_COEFF).

        Returns
        -------
        tuple
            The :class:`filters.foton.FotonFile` and the file's stamp, for
            :meth:`load_coefficients`.

        Raises
        ------
        ValueError
            The file cannot be read, is malformed (the message names its line)
            or has another rate, or a module's sections are refused.
        """
        if self.model.foton is None:
            raise ValueError(f"model {self.model.name} has no foton file")
        stamp = self._stamp()
        try:
            ff = load_foton(self.model)
        except OSError as exc:
            raise ValueError(f"{self.model.foton}: {exc.strerror or exc}") from None
        scratch = ModuleBank(1, self.rate, form=self.bank.form)   # checks, touching nothing live
        for name in self.program.filters:
            scratch.stage(0, ff.modules.get(name))
        return ff, stamp

    def load_coefficients(self, read) -> None:
        """Take in coefficients read by :meth:`read_coefficients` (between blocks).

        As the RCG's "COEFF LOAD": every module takes its new sections;
        only sections whose coefficients changed lose their history.
        """
        ff, stamp = read
        for name, m in self.program.filters.items():
            self.bank.stage(m, ff.modules.get(name))
            self.bank.write(m, "RSET", 1)
        self.program.fotonfile = ff
        self._foton_stamp = self._foton_now = stamp
        self.message = "Coeff load complete"

    def _stamp(self):
        """The foton file's modification stamp (for CFC)."""
        f = self.model.foton
        if f is None:
            return None
        try:
            st = os.stat(f)
        except OSError:
            return ("missing",)
        return (st.st_mtime_ns, st.st_size)

    # ------------------------------------------------------------------ clocks
    def stop(self) -> None:
        """Make :meth:`run` return after the block in progress (safe from any thread)."""
        self._stop = True

    def run(self, blocks: int | None = None, seconds: float | None = None,
            record_lateness: bool = False) -> int:
        """Run blocks on the runner's clock; returns the number of blocks run.

        Parameters
        ----------
        blocks : int, optional
            Stop after this many blocks.
        seconds : float, optional
            Stop after this much model time (``seconds * rate / block`` blocks).
            With neither, run until :meth:`stop`.
        record_lateness : bool
            Keep each block's start lateness (timer clock) in ``self.lateness``.
        """
        if blocks is None and seconds is not None:
            blocks = int(round(seconds * self.rate / self.n))
        if blocks is None:
            blocks = float("inf")
        self._stop = False
        period = self.n / self.rate
        done = 0
        # everything allocated so far lives as long as the runner: keep the cyclic
        # collector from walking it between blocks (its full passes take milliseconds)
        gc.freeze()
        pacer = Pacer(period, time.perf_counter() + 2 * period) if self.clock == "timer" else None
        while done < blocks and not self._stop:
            if pacer is not None:
                lateness = pacer.wait()
                if record_lateness:
                    self.lateness.append(lateness)
            if self.step(deadline=None if pacer is None else pacer.deadline):
                done += 1
        return done


def wait_until(t: float) -> float:
    """Wait until ``t`` on the :func:`time.perf_counter` clock; return how late we got there.

    Sleeps until :data:`SPIN_MARGIN` before ``t`` and spins the rest: waking
    from a sleep costs tens of microseconds with millisecond outliers, a spin
    gives the best tails. Never use this under SCHED_FIFO (the kernel's
    real-time throttling stalls a spinning process for 50 ms every second).

    Parameters
    ----------
    t : float
        Absolute time, s, on the ``perf_counter`` clock.

    Returns
    -------
    float
        Seconds between ``t`` and the moment the wait ended (>= 0).
    """
    now = time.perf_counter()
    if t - now > SPIN_MARGIN:
        time.sleep(t - now - SPIN_MARGIN)
    while True:
        now = time.perf_counter()
        if now >= t:
            return now - t


class Pacer:
    """Absolute block deadlines ``t0 + k * period``, as a virtual IOP keeps them.

    Deadlines never drift: block ``k`` is due at ``t0 + k * period`` however
    late the blocks before it ran, and a late block is neither skipped nor
    rerun. Use it as ::

        pacer = Pacer(period, t0)
        while running:
            pacer.wait()
            runner.step(deadline=pacer.deadline)

    Parameters
    ----------
    period : float
        Block period, s.
    t0 : float
        When block 0 is due, s on the :func:`time.perf_counter` clock.

    Attributes
    ----------
    k : int
        The next block to wait for.
    due : float or None
        When the block last waited for was due.
    deadline : float or None
        When that block must end: the next block's due time.
    """

    def __init__(self, period: float, t0: float):
        if not period > 0:
            raise ValueError(f"Pacer period {period!r}: expected a positive number of seconds")
        self.period = float(period)
        self.t0 = float(t0)
        self.k = 0
        self.due = None
        self.deadline = None

    def wait(self) -> float:
        """Wait for the next block's due time; return its start lateness, s."""
        self.due = self.t0 + self.k * self.period
        late = wait_until(self.due)
        self.deadline = self.t0 + (self.k + 1) * self.period   # the next due time, to the last bit
        self.k += 1
        return late
