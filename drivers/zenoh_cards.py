"""The runner-side card driver over Zenoh (``docs/protocol.md``).

:class:`ZenohCards` implements :class:`drivers.base.CardDriver` against any
card host that speaks the protocol: the ``sim_hw`` card server or a hardware
bridge. It learns the cards from ``cards/<host>/info``, refusing a host of
another major protocol version; receives ADC blocks on a callback thread
(decoding and checking each header there); hands the runner one complete,
in-sequence set of blocks per ``read_adc``; and publishes DAC blocks.

The blocks are checked and gathered into sets on the Zenoh callback thread,
and only a complete set is handed to the runner's thread: one wake-up of the
runner per set, however many cards (a wake-up of a waiting thread, with the
GIL handed over, costs tens of microseconds here). A runner may instead take
each set on that callback thread itself (:meth:`ZenohCards.deliver_to`), as
the daemon does: then no other thread wakes at all between the ADC set's
arrival and the DAC block's publication.

Sequencing follows the IOP: after the first set, each ADC set must carry the
cycle that follows the previous one. A block with an earlier cycle (a
duplicate or a re-send) or a later one (a stamp out of sequence) is counted
and dropped. When no complete set arrives within the timeout, or the card
host's liveliness token disappears, ``read_adc`` raises
:class:`drivers.base.AdcTimeout`; the next set that arrives, whatever its
cycle, starts a new sequence, so the link resumes on its own when the cards
come back.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from drivers import wire
from drivers.base import AdcBlock, AdcTimeout, BadBlock, CardSpec, DacBlock
from drivers.zenoh_entities import realtime_publisher, undeclare_all

_GONE = object()  # queued when the card host's liveliness token is deleted


@dataclass
class LinkStats:
    """What the driver counted.

    Attributes
    ----------
    sets : int
        Complete ADC sets gathered (each handed to the runner in turn).
    malformed : int
        ADC blocks dropped for a malformed header, unknown card or wrong shape.
    version : int
        ADC blocks dropped for an incompatible protocol version.
    stale : int
        ADC blocks dropped because their cycle was already delivered
        (duplicates, lockstep re-sends).
    out_of_sequence : int
        ADC blocks dropped because their cycle is ahead of the expected one.
    timeouts : int
        ``read_adc`` calls that raised :class:`AdcTimeout`.
    resyncs : int
        Times a new sequence was started after a timeout.
    last_error : str
        The text of the last drop or timeout.
    """

    sets: int = 0
    malformed: int = 0
    version: int = 0
    stale: int = 0
    out_of_sequence: int = 0
    timeouts: int = 0
    resyncs: int = 0
    last_error: str = ""


class ZenohCards:
    """A :class:`drivers.base.CardDriver` whose cards are reached over Zenoh.

    Parameters
    ----------
    session : zenoh.Session
        An open session; the driver does not close it.
    ifo : str
        Site prefix, e.g. ``"X1"``.
    host : str
        Card host name (one I/O chassis; the world's platform name in
        simulation), e.g. ``"P1"``.
    info_timeout : float
        Seconds to wait for the card host to answer ``configure``.
    """

    def __init__(self, session: zenoh.Session, ifo: str, host: str, *, info_timeout: float = 5.0):
        self.session, self.ifo, self.host = session, ifo, host
        self.info_timeout = info_timeout
        self.stats = LinkStats()
        self.adc_specs: list[CardSpec] = []
        self.dac_specs: list[CardSpec] = []
        self.info: dict = {}
        #: whether the card host paces blocks by the wall clock (realtime), known after configure
        self.paced = True
        self.block = 0
        self.rate = 0
        self._sets: queue.SimpleQueue = queue.SimpleQueue()   # complete sets, or _GONE
        self._lock = threading.Lock()   # the sequencing state, shared with the callback thread
        self._entities: list = []
        self._dac_pubs: list = []
        self._expected: int | None = None
        self._last_cycle: int | None = None
        self._pending: dict[int, wire.Block] = {}
        self._pending_cycle: int | None = None
        self._on_set = None     # deliver_to's handlers, or None: sets are queued for read_adc
        self._on_lost = None

    # ------------------------------------------------------------ lifecycle

    def configure(self) -> tuple[list[CardSpec], list[CardSpec]]:
        """Ask the card host for its cards.

        Returns
        -------
        (adc_specs, dac_specs)

        Raises
        ------
        drivers.wire.ProtocolMismatch
            The host speaks another major version (the text names both).
        TimeoutError
            No card host answered on ``rts/<ifo>/cards/<host>/info``.
        """
        key = wire.card_key(self.ifo, self.host, "info")
        deadline = time.monotonic() + self.info_timeout
        while True:
            # A query finds no queryable until the link and the declarations are up: retry.
            replies = list(self.session.get(key, payload=wire.encode_json({"role": "runner"}),
                                            timeout=max(0.05, min(1.0, deadline - time.monotonic()))))
            if replies:
                break
            if time.monotonic() >= deadline:
                raise TimeoutError(f"no card host answered on {key} within {self.info_timeout:g} s")
            time.sleep(0.05)
        reply = replies[0]
        if reply.ok is None:
            text = reply.err.payload.to_bytes().decode(errors="replace")
            try:
                text = wire.decode_json(text.encode(), "info refusal").get("error", text)
            except (wire.ProtocolMismatch, ValueError):
                pass
            if "protocol" in text:
                raise wire.ProtocolMismatch(f"{key}: {text}")
            raise RuntimeError(f"{key} refused: {text}")
        info = wire.decode_json(reply.ok.payload.to_bytes(), f"reply from {key}")
        self.info = info
        self.rate, self.block = int(info["rate"]), int(info["block"])
        self.paced = info.get("clock") == "realtime"
        self.adc_specs = [CardSpec("adc", int(c["index"]), c["model"], int(c["channels"]),
                                   int(c["bits"]), int(c["rate"]), int(c.get("fraction_bits", 0)))
                          for c in info["adc"]]
        self.dac_specs = [CardSpec("dac", int(c["index"]), c["model"], int(c["channels"]),
                                   int(c["bits"]), int(c["rate"]), int(c.get("fraction_bits", 0)))
                          for c in info["dac"]]
        return self.adc_specs, self.dac_specs

    def activate(self) -> None:
        """Subscribe to the ADC blocks, declare the DAC publishers and the runner token."""
        if not self.adc_specs and not self.dac_specs:
            self.configure()
        self._expected = None
        adc_by_index = {s.index: s for s in self.adc_specs}
        where = wire.card_key(self.ifo, self.host, "adc")

        def on_adc(sample: zenoh.Sample) -> None:
            try:
                blk = wire.decode_card_block(sample.payload.to_bytes(), wire.ADC, where,
                                             adc_by_index, self.block)
            except wire.ProtocolMismatch as exc:
                self.stats.version += 1
                self.stats.last_error = f"{where}: {exc}"
                return
            except BadBlock as exc:
                self.stats.malformed += 1
                self.stats.last_error = str(exc)
                return
            with self._lock:
                done = self._accept(blk)
            if done is None:
                return
            on_set = self._on_set
            if on_set is None:
                self._sets.put(done)
            else:
                self._last_cycle = done[0].cycle
                on_set(done)

        def on_alive(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                on_lost = self._on_lost
                if on_lost is None:
                    self._sets.put(_GONE)
                else:
                    on_lost(f"card host {wire.card_key(self.ifo, self.host, 'alive')} is gone "
                            "(liveliness token deleted)")

        self._entities.append(self.session.declare_subscriber(f"{where}/*", on_adc))
        self._entities.append(self.session.liveliness().declare_subscriber(
            wire.card_key(self.ifo, self.host, "alive"), on_alive))
        self._dac_pubs = [
            realtime_publisher(self.session, wire.card_key(self.ifo, self.host, f"dac/{s.index}"))
            for s in self.dac_specs
        ]
        self._entities += self._dac_pubs
        self._entities.append(self.session.liveliness().declare_token(
            wire.card_key(self.ifo, self.host, "runner")))

    def deactivate(self) -> None:
        """Stop receiving and sending blocks (the configuration is kept)."""
        undeclare_all(self._entities)
        self._entities.clear()
        self._dac_pubs = []

    def close(self) -> None:
        """Deactivate; the session belongs to the caller and stays open."""
        self.deactivate()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ blocks

    def deliver_to(self, on_set=None, on_lost=None) -> None:
        """Hand each complete ADC set to ``on_set`` on Zenoh's callback thread.

        Instead of queueing the sets for :meth:`read_adc`, the driver calls
        ``on_set(blocks)`` (blocks as :meth:`read_adc` returns them) on the
        thread that assembled the set, and :meth:`write_dac` may be called
        from it; sets come one at a time, in sequence. ``on_lost(why)`` is
        called there when the card host's liveliness token disappears. The
        caller watches for the ADC timeout itself and then calls
        :meth:`resync`. Without arguments, sets go to :meth:`read_adc` again.

        Parameters
        ----------
        on_set : callable, optional
            ``on_set(list of AdcBlock)``, True when the model ran the set (a
            stopping or halted daemon drops it: a card recording must not
            hold it, :class:`drivers.replay.RecordingCards`).
        on_lost : callable, optional
            ``on_lost(str)``, the reason.
        """
        self._on_lost = on_lost if on_set is not None else None
        self._on_set = on_set

    def resync(self, why: str) -> None:
        """Declare the ADC lost: count a timeout, and let the next set start a new sequence.

        :meth:`read_adc` does this itself when it times out; a caller of
        :meth:`deliver_to` calls it when no set came within its timeout.
        """
        with self._lock:
            self.stats.timeouts += 1
            self.stats.last_error = why
            self._expected = None
            self._pending.clear()
            self._pending_cycle = None

    def read_adc(self, timeout: float) -> list[AdcBlock]:
        """Wait for the next complete set of ADC blocks, one per ADC card.

        Parameters
        ----------
        timeout : float
            Seconds; the RCG's ADC timeout is 0.1.

        Returns
        -------
        list of AdcBlock
            Ordered as :attr:`adc_specs`.

        Raises
        ------
        drivers.base.AdcTimeout
            No complete set within ``timeout``, or the card host went away.
        """
        try:
            item = self._sets.get(timeout=timeout) if timeout > 0 else self._sets.get_nowait()
        except queue.Empty:
            self._lose_sync(f"no complete ADC set from {wire.card_key(self.ifo, self.host, 'adc')} "
                            f"within {timeout * 1e3:.0f} ms (expected cycle {self._expected})")
        if item is _GONE:
            self._lose_sync(f"card host {wire.card_key(self.ifo, self.host, 'alive')} is gone "
                            "(liveliness token deleted)")
        self._last_cycle = item[0].cycle
        return item

    def _lose_sync(self, why: str):
        self.resync(why)
        raise AdcTimeout(why)

    def _accept(self, blk: wire.Block) -> list[AdcBlock] | None:
        if self._expected is not None:
            if blk.cycle < self._expected:
                self.stats.stale += 1
                return None
            if blk.cycle > self._expected:
                self.stats.out_of_sequence += 1
                self.stats.last_error = (f"{wire.card_key(self.ifo, self.host, 'adc')}/{blk.card}: "
                                         f"cycle stamp {blk.cycle}, expected {self._expected}")
                return None
        elif self._pending_cycle is None or blk.cycle > self._pending_cycle:
            # Starting a sequence: follow the newest cycle seen.
            if self._pending:
                self.stats.stale += len(self._pending)
            self._pending.clear()
            self._pending_cycle = blk.cycle
        elif blk.cycle < self._pending_cycle:
            self.stats.stale += 1
            return None
        if blk.card in self._pending:
            self.stats.stale += 1
            return None
        self._pending[blk.card] = blk
        if len(self._pending) < len(self.adc_specs):
            return None
        if self._expected is None and self.stats.sets:
            self.stats.resyncs += 1
        out = [AdcBlock(s.index, blk.cycle, self._pending[s.index].gps_ns,
                        self._pending[s.index].data.astype(np.int32, copy=False))
               for s in self.adc_specs]
        self._pending.clear()
        self._pending_cycle = None
        self._expected = blk.cycle + self.block
        self.stats.sets += 1
        return out

    def write_dac(self, blocks: list[DacBlock]) -> None:
        """Publish one DAC block per DAC card, answering the last ADC set.

        Raises
        ------
        drivers.base.BadBlock
            A block names an unknown card, has the wrong number of samples
            or more channels than the card, or its cycle is not that of the
            last ADC set read (nothing is sent). A block with fewer channels
            than the card is padded with zeros.
        """
        by_index = {s.index: (pos, s) for pos, s in enumerate(self.dac_specs)}
        frames = []
        for b in blocks:
            if b.card not in by_index:
                raise BadBlock(f"DAC block for card {b.card}: {self.host} has DAC cards "
                               f"{sorted(by_index)}")
            pos, spec = by_index[b.card]
            counts = np.asarray(b.counts)
            if counts.ndim != 2 or counts.shape[0] != self.block or counts.shape[1] > spec.channels:
                raise BadBlock(f"DAC block for {self.host} DAC{b.card}: shape {counts.shape}, "
                               f"expected ({self.block}, {spec.channels})")
            if counts.shape[1] < spec.channels:
                # Channels the model does not drive output zero, as on the RCG.
                counts = np.pad(counts, ((0, 0), (0, spec.channels - counts.shape[1])))
            if b.cycle != self._last_cycle:
                raise BadBlock(f"DAC block for {self.host} DAC{b.card}: cycle {b.cycle}, expected "
                               f"{self._last_cycle} (the cycle of the ADC set it answers)")
            frames.append((pos, wire.encode_block(wire.DAC, b.card, self.rate, b.cycle, b.gps_ns,
                                                  counts.astype(np.int32, copy=False))))
        for pos, frame in frames:
            self._dac_pubs[pos].put(frame)
