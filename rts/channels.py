"""Channels: the names, types and access rules of everything a model exposes.

Names are LIGO names. A model's own channels are ``IFO:SYS-NAME_SUFFIX``
(filter-module records and test points, matrix elements, EPICS inputs and
outputs, DACKILL records, part outputs as test points); its diagnostics are
``IFO:FEC-<dcuid>_NAME``. Readbacks (read-only records) show the model as it
was at the last 16 Hz boundary, as EPICS does; settings read back what was
last applied. Writes are validated when they are made and refused with a
reason naming the channel; an accepted write is applied at a cycle chosen
by the runner, between two kernel calls.
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from filters import records as R
from filters.kernel import MI_REQ as K_MI_REQ
from filters.kernel import NMI as K_NMI
from filters.records import RecordError
from rts import kernel as K
from rts.model import ModelError


class ChannelError(ValueError):
    """A read or write refused; the message names the channel and says why."""


@dataclass
class Channel:
    """One channel.

    Attributes
    ----------
    name : str
        Full LIGO name.
    type : {"float", "int", "str"}
    readonly : bool
    units : str
    rate : int
        16 for EPICS records, the model rate for test points.
    doc : str
    read : callable
        Returns the current (readback) value.
    validate : callable or None
        Checks a value and returns it in the channel's type, raising
        :class:`ChannelError`.
    apply : callable or None
        Applies a validated value (called by the runner between blocks).
    testpoint : tuple or None
        The kernel's test-point source when the channel has per-cycle samples.
    par_slot : tuple or None
        ``("live", i)`` or ``("snapshot", i)`` when the value is simply
        ``float(par[i])`` of the runner's live parameters or of its 16 Hz
        snapshot: read many at once by :meth:`ChannelTable.record_values`.
    """

    name: str
    type: str
    readonly: bool
    units: str
    rate: int
    doc: str
    read: Callable[[], Any]
    validate: Callable[[Any], Any] | None = None
    apply: Callable[[Any], None] | None = None
    testpoint: tuple | None = None
    par_slot: tuple | None = None

    def info(self) -> dict:
        """``{name, type, readonly, units, rate, doc}`` for listings."""
        return {"name": self.name, "type": self.type, "readonly": self.readonly,
                "units": self.units, "rate": self.rate, "doc": self.doc}


def number(name: str, kind: str = "float", low: float = -math.inf, high: float = math.inf):
    """A validator for a numeric channel: finite, in ``[low, high]``, integer if ``kind`` is int."""

    def check(value):
        if isinstance(value, bool) or isinstance(value, (str, bytes)):
            raise ChannelError(f"{name}: {value!r} refused: expected a number")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ChannelError(f"{name}: {value!r} refused: expected a number") from None
        if not math.isfinite(v):
            raise ChannelError(f"{name}: {value!r} refused: expected a finite number")
        if kind == "int":
            if v != int(v):
                raise ChannelError(f"{name}: {value!r} refused: expected an integer")
            v = int(v)
        if not low <= v <= high:
            raise ChannelError(f"{name}: {value!r} refused: expected a value in [{low:g}, {high:g}]")
        return v

    return check


class ChannelTable:
    """Every channel of one runner, by name.

    Parameters
    ----------
    runner : rts.runner.Runner
        Gives the program, the live state and the 16 Hz snapshot.
    """

    def __init__(self, runner):
        self.runner = runner
        self._by_name: dict[str, Channel] = {}
        self._owner: dict[str, str] = {}
        self._part = None
        self._rb_plan = None
        self._swstr_seen: dict[int, str] = {}
        self._build()

    # ------------------------------------------------------------------
    def __contains__(self, name):
        return name in self._by_name

    def __getitem__(self, name) -> Channel:
        try:
            return self._by_name[name]
        except KeyError:
            raise ChannelError(f"{name}: no such channel in model "
                               f"{self.runner.model.name}") from None

    def __iter__(self):
        return iter(self._by_name.values())

    def record_values(self) -> dict:
        """Every record's value (no test points) at once, for the 16 Hz publication.

        The same values one ``read`` per record gives, but the filter
        modules' readbacks come from one vectorised pass over the 16 Hz
        snapshot (:meth:`filters.kernel.ModuleBank.readbacks`) rather than a
        thousand calls: this runs on a publisher thread beside the cycle
        thread and shares its interpreter.
        """
        if self._rb_plan is None:
            self._rb_plan = self._plan_record_values()
        slots, slot_list, by_suffix, in_par, others = self._rb_plan
        r = self.runner
        snap, live = r.snapshot["bank"], r.bank
        rb = {k: v[slots].tolist() for k, v in snap.readbacks().items()}
        rb.update(live.setting_readbacks(slot_list))
        live_req = live.mi[K_MI_REQ::K_NMI][slots]
        values = {}
        for sfx, names in by_suffix.items():
            if sfx in rb and sfx not in ("SW1S", "SW2S"):
                vals = rb[sfx]
            elif sfx == "SW1S":
                vals = (live_req & 0xFFFF).tolist()
            elif sfx == "SW2S":
                vals = ((live_req >> 16) & 0xFFFF).tolist()
            elif sfx == "SWSTR":
                vals = [self._swstr(v) for v in rb["SWSTAT"]]
            elif sfx.startswith("Name"):
                i = int(sfx[4:])
                vals = [snap.labels[m][i] for m in slot_list]
            elif sfx in ("SW1", "SW2", "RSET"):
                vals = [0] * len(slot_list)
            else:
                vals = [live.read(m, sfx) for m in slot_list]
            values.update(zip(names, vals))
        for where, (names, index) in in_par.items():
            par = r.par if where == "live" else r.snapshot["par"]
            values.update(zip(names, par[index].tolist()))
        for c in others:
            values[c.name] = c.read()
        return values

    def _swstr(self, swstat: int) -> str:
        """SWSTR of a SWSTAT value, remembered: a model's modules show few distinct ones."""
        text = self._swstr_seen.get(swstat)
        if text is None:
            text = self._swstr_seen[swstat] = R.swstr(swstat)
        return text

    def _plan_record_values(self):
        prog = self.runner.program
        pre = prog.model.prefix
        slots = list(prog.filters.values())
        by_suffix = {sfx: [f"{pre}{name}_{sfx}" for name in prog.filters] for sfx in R.RECORDS}
        filter_records = {n for names in by_suffix.values() for n in names}
        records = [c for c in self if c.testpoint is None]
        rest = [c for c in records if c.name not in filter_records]
        in_par = {}
        for where in ("live", "snapshot"):
            chans = [c for c in rest if c.par_slot and c.par_slot[0] == where]
            in_par[where] = ([c.name for c in chans],
                             np.array([c.par_slot[1] for c in chans], dtype=np.int64))
        others = [c for c in rest if c.par_slot is None]
        return np.array(slots, dtype=np.int64), slots, by_suffix, in_par, others

    def match(self, pattern: str = "*") -> list[Channel]:
        """Channels whose name matches a shell glob, in table order."""
        return [c for n, c in self._by_name.items() if fnmatch.fnmatchcase(n, pattern)]

    def add(self, ch: Channel):
        """Add a channel; a name given by two parts is an error in the model file."""
        if ch.name in self._by_name:
            model = self.runner.model
            mine, other = self._part, self._owner[ch.name]
            line = model.parts[mine].line if mine in model.parts else 1
            raise ModelError([f"{model.path}:{line}: part {mine!r}: channel {ch.name} is also "
                              f"a channel of {other}"])
        self._by_name[ch.name] = ch
        self._owner[ch.name] = repr(self._part) if self._part in self.runner.model.parts \
            else "the front end"

    # ------------------------------------------------------------------
    def _build(self):
        r = self.runner
        prog = r.program
        model = prog.model
        pre = model.prefix
        rate = model.rate
        for name, m in prog.filters.items():
            self._part = name
            self._filter(pre + name, m, rate)
        for name, lay in prog.parts.items():
            self._part = name
            part = model.parts[name]
            full = pre + name
            if lay.type == "matrix":
                self._matrix(full, lay, part)
            elif lay.type == "epics_in":
                p = lay.p
                self.add(Channel(full, "float", False, part.params["units"], 16, "EPICS input",
                                 lambda p=p: float(r.par[p]),
                                 number(full, "float", part.params["min"], part.params["max"]),
                                 lambda v, p=p: r.par.__setitem__(p, v), par_slot=("live", p)))
            elif lay.type == "epics_out":
                p = lay.p
                self.add(Channel(full, "float", True, part.params["units"], 16, "EPICS readback",
                                 lambda p=p: float(r.snapshot["par"][p]),
                                 par_slot=("snapshot", p)))
            elif lay.type == "dackill":
                self._dackill(full, lay)
        owner = {lay.out + k: name for name, lay in prog.parts.items() for k in range(lay.n_out)}
        for tp, s in prog.signals.items():
            self._part = owner[s]
            full = pre + tp
            if full in self and self._owner[full] == repr(self._part):
                continue    # an EPICS input's value is its own test point
            self.add(Channel(full, "float", True, "", rate, "part output (test point)",
                             lambda s=s: float(r.snapshot["sig"][s]),
                             testpoint=(K.TP_SIGNAL, s)))
        self._part = None
        self._fec(model)

    def _filter(self, full, m, rate):
        r = self.runner
        for suffix, rec in R.RECORDS.items():
            name = f"{full}_{suffix}"
            if rec.readonly:
                read = (lambda m=m, sfx=suffix: r.snapshot["bank"].read(m, sfx))
                self.add(Channel(name, rec.kind, True, rec.units, 16, rec.doc, read))
                continue

            def check(value, sfx=suffix, name=name):
                try:
                    return R.validate(sfx, value)
                except RecordError as exc:
                    raise ChannelError(f"{name}: {value!r} refused: {exc}") from None

            self.add(Channel(name, rec.kind, False, rec.units, 16, rec.doc,
                             lambda m=m, sfx=suffix: r.bank.read(m, sfx), check,
                             lambda v, m=m, sfx=suffix: r.bank.write(m, sfx, v)))
        for tp in R.TESTPOINTS:
            self.add(Channel(f"{full}_{tp}", "float", True, "counts", rate, f"test point {tp}",
                             lambda m=m, tp=tp: r.snapshot["bank"].read(m, tp),
                             testpoint=(K.TP_KINDS[tp], m)))

    def _matrix(self, full, lay, part):
        r = self.runner
        rows, cols = lay.aux, lay.n_in
        nel = rows * cols
        if lay.op == K.OP_MATRIX:
            for i in range(rows):
                for j in range(cols):
                    e = lay.p + i * cols + j
                    name = f"{full}_{i + 1}_{j + 1}"
                    self.add(Channel(name, "float", False, "", 16, "matrix element",
                                     lambda e=e: float(r.par[e]), number(name),
                                     lambda v, e=e: r.par.__setitem__(e, v),
                                     par_slot=("live", e)))
            return
        p = lay.p
        self.add(Channel(f"{full}_TRAMP", "float", False, "s", 16, "ramp time of LOAD_MATRIX",
                         lambda: float(r.par[p]), number(f"{full}_TRAMP", "float", 0.0),
                         lambda v: r.par.__setitem__(p, v)))
        self.add(Channel(f"{full}_LOAD_MATRIX", "int", False, "", 16,
                         "momentary: 1 loads SETTING at the next cycle % (rate/16) == 10",
                         lambda: int(r.ist[lay.s]), number(f"{full}_LOAD_MATRIX", "int", 0, 1),
                         lambda v: r.ist.__setitem__(lay.s, 1) if v else None))
        for i in range(rows):
            for j in range(cols):
                e = i * cols + j
                st = p + 1 + nel + e * K.RAMP_SIZE
                sname = f"{full}_SETTING_{i + 1}_{j + 1}"
                self.add(Channel(sname, "float", False, "", 16, "matrix element setting",
                                 lambda e=e: float(r.par[p + 1 + e]), number(sname),
                                 lambda v, e=e: r.par.__setitem__(p + 1 + e, v),
                                 par_slot=("live", p + 1 + e)))
                self.add(Channel(f"{full}_{i + 1}_{j + 1}", "float", True, "", 16,
                                 "matrix element in use (ramped)",
                                 lambda st=st: float(r.snapshot["par"][st + K.RAMP_VAL]),
                                 par_slot=("snapshot", st + K.RAMP_VAL)))
                self.add(Channel(f"{full}_RAMPING_{i + 1}_{j + 1}", "int", True, "", 16,
                                 "1 while the element ramps",
                                 lambda st=st: int(r.snapshot["par"][st + K.RAMP_ACTIVE] != 0)))

    def _dackill(self, full, lay):
        r = self.runner
        s, p = lay.s, lay.p
        self.add(Channel(f"{full}_STATE", "int", True, "", 16, "0 tripped, 1 OK, 2 bypass",
                         lambda: int(r.snapshot["ist"][s])))
        for rec, bit, doc in (("RESET", K.DK_REQ_RESET, "momentary: re-arm if healthy"),
                              ("PANIC", K.DK_REQ_PANIC, "momentary: trip now"),
                              ("BPSET", K.DK_REQ_BPSET, "momentary: bypass for BPTIME")):
            name = f"{full}_{rec}"
            self.add(Channel(name, "int", False, "", 16, doc, lambda: 0, number(name, "int", 0, 1),
                             lambda v, bit=bit: r.ist.__setitem__(s + 2, r.ist[s + 2] | bit)
                             if v else None))
        self.add(Channel(f"{full}_BPTIME", "float", False, "s", 16, "bypass duration",
                         lambda: float(r.par[p + 1]), number(f"{full}_BPTIME", "float", 0.0, 1e6),
                         lambda v: r.par.__setitem__(p + 1, v)))

    def _coeff_load(self, fec):
        """``LOAD_NEW_COEFF``: the file is read and checked when written, taken in between blocks."""
        r = self.runner
        name = fec + "LOAD_NEW_COEFF"
        press = number(name, "int", 0, 1)

        def check(value):
            if not press(value):
                return None
            try:
                return r.read_coefficients()
            except ValueError as exc:
                r.message = f"Coeff load failed: {exc}"
                raise ChannelError(f"{name}: refused: {exc}") from None

        self.add(Channel(name, "int", False, "", 16,
                         "momentary: read the foton file again and load every module",
                         lambda: 0, check,
                         lambda read: r.load_coefficients(read) if read is not None else None))
        self.add(Channel(fec + "MSG", "str", True, "", 16, "message of the last coefficient load",
                         lambda: r.message))

    def _fec(self, model):
        r = self.runner
        d = r.diag
        fec = model.fec_prefix

        def ro(name, kind, units, doc, read):
            self.add(Channel(fec + name, kind, True, units, 16, doc, read))

        ro("CPU_METER", "float", "us", "longest cycle in the last second", lambda: d.cpu_meter)
        ro("CPU_METER_MAX", "float", "us", "longest cycle since DIAG_RESET", lambda: d.cpu_meter_max)
        ro("USR_TIME", "float", "us", "cycle time of the last block", lambda: d.usr_time)
        ro("ADC_WAIT", "float", "us", "longest wait for ADC data in the last second",
           lambda: d.adc_wait)
        ro("CYCLE_CNT", "int", "", "cycle within the GPS second", lambda: d.cycle_cnt)
        ro("TIME_DIAG", "int", "s", "GPS seconds", lambda: d.time_diag)
        ro("STATE_WORD", "int", "", "FE_ERROR bits (see rts.diagnostics)", lambda: d.state_word)
        ro("DIAG_WORD", "int", "", "latched diagnostic bits", lambda: d.diag_word)
        ro("FE_STATUS", "int", "", "0 unconfigured, 1 inactive, 2 active, 3 halted, -7 ADC timeout",
           lambda: d.fe_status)
        ro("OVERRUN_CNT", "int", "", "blocks late since DIAG_RESET", lambda: d.overruns)
        ro("OVERRUN_SEC", "int", "", "blocks late in the last second",
           lambda: d.overruns_last_second)
        ro("DAQ_DROPPED", "int", "", "blocks a DAQ or test-point sink refused or dropped "
           "since start (each also raises STATE_WORD's DAQ bit)", lambda: d.daq_dropped)
        for name, doc, fn in (("DIAG_RESET", "momentary: clear DIAG_WORD, CPU_METER_MAX, "
                               "OVERRUN_CNT", d.diag_reset),
                              ("OVERFLOW_RESET", "momentary: clear overflow accumulators",
                               d.overflow_reset)):
            self.add(Channel(fec + name, "int", False, "", 16, doc, lambda: 0,
                             number(fec + name, "int", 0, 1),
                             lambda v, fn=fn: fn() if v else None))
        self._coeff_load(fec)
        for kind, cols, cnt, acc in (("ADC", d.adc_channels, d.adc_over, d.adc_over_acc),
                                     ("DAC", d.dac_channels, d.dac_over, d.dac_over_acc)):
            for i, (card, ch) in enumerate(cols):
                ro(f"{kind}_OVERFLOW_{card}_{ch}", "int", "", "overflows in the last second",
                   lambda cnt=cnt, i=i: int(cnt[i]))
                ro(f"{kind}_OVERFLOW_ACC_{card}_{ch}", "int", "",
                   "overflows since OVERFLOW_RESET", lambda acc=acc, i=i: int(acc[i]))
        for k, card in enumerate(d.dac_cards):
            ro(f"DAC_STAT_{card}", "int", "", "DAC card status: 0x1 found, 0x2 timing, "
               "0x4 no overflow, 0x8 FIFO, 0x10 watchdog; set while all is well",
               lambda k=k: int(d.dac_stat[k]))
        for k, ipc in enumerate(r.program.ipc_rx):
            ro(f"IPC_{ipc}_ER", "int", "", "IPC errors in the last second",
               lambda k=k: int(r.ipc_errors_last_second[k]))
            ro(f"IPC_{ipc}_ET", "int", "", "IPC errors since start", lambda k=k: int(r.ipc_errors(k)))
