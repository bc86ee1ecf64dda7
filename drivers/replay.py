"""The replay backend: ADC blocks from an MCAP recording, fed to a model as if the cards sent them.

A card recording is an MCAP file with one channel per ADC card, its topic
the card's key expression (``rts/<ifo>/cards/<host>/adc/<n>``,
docs/protocol.md) and its messages the ADC block frames exactly as the wire
carries them (the 40-byte header, then the little-endian counts), each
logged at its block's GPS time. The metadata record ``gemini-rts.cards``
describes the card set (the host's ``info`` reply, as JSON under ``info``).

:class:`RecordingCards` wraps any driver and records every ADC set the
runner receives from it (``rts run --record-adc``); :class:`ReplayCards`
reads such a file back as a driver (``rts run --replay``): the same sets in
the same order, so that a model run against it computes what it computed
against the cards, whatever it writes to its DAC. Replay is not paced by a
wall clock; the recording's end ends the run (:class:`ReplayEnded`).
"""

from __future__ import annotations

import json
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

from drivers import wire
from drivers.base import AdcBlock, BadBlock, CardSpec

#: name of the metadata record that describes the card set
METADATA_NAME = "gemini-rts.cards"
#: message encoding of the frames (docs/protocol.md, "ADC and DAC blocks")
ENCODING = "gemini-rts.block"


class ReplayEnded(EOFError):
    """Every ADC set of the recording has been read."""


def _card(spec: CardSpec) -> dict:
    return {"index": spec.index, "model": spec.model, "channels": spec.channels, "bits": spec.bits,
            "rate": spec.rate, "fraction_bits": spec.fraction_bits}


class RecordingCards:
    """A driver that records every ADC set its inner driver delivers, and passes everything through.

    Parameters
    ----------
    driver : drivers.base.CardDriver
        The cards (Zenoh, in process, ...).
    path : str or pathlib.Path
        The MCAP file to write (replaced if it exists).
    ifo, host : str
        For the topics: the cards' key expressions.
    block : int
        Card samples per block.
    """

    def __init__(self, driver, path, ifo: str, host: str, block: int):
        self.driver = driver
        self.path = Path(path)
        self.ifo, self.host, self.block = ifo, host, int(block)
        self.sets = 0
        self._file = None
        self._writer = None
        self._channels: dict[int, int] = {}
        self._rate = 0
        if hasattr(driver, "deliver_to"):  # a driver that hands its sets over, recorded on the way
            self.deliver_to = self._deliver_to

    def __getattr__(self, name):
        # what the runner or the daemon asks of the cards beyond the interface
        # (paced, dac_status, resync, ...) is the inner driver's
        return getattr(self.driver, name)

    def configure(self):
        """The inner driver's cards; opens the recording and describes them in it."""
        adc, dac = self.driver.configure()
        rate = adc[0].rate if adc else (dac[0].rate if dac else 0)
        self._rate = rate
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file)
        self._writer.start(profile="", library="gemini-rts card recording")
        clock = "realtime" if getattr(self.driver, "paced", False) else "lockstep"
        info = wire.card_set_info(self.host, rate, self.block, clock, [_card(s) for s in adc],
                                  [_card(s) for s in dac])
        self._writer.add_metadata(METADATA_NAME, {"ifo": self.ifo, "info": json.dumps(info)})
        schema = self._writer.register_schema(name="", encoding="", data=b"")
        for s in adc:
            self._channels[s.index] = self._writer.register_channel(
                topic=wire.card_key(self.ifo, self.host, f"adc/{s.index}"),
                message_encoding=ENCODING, schema_id=schema)
        return adc, dac

    def activate(self):
        """Activate the inner driver."""
        self.driver.activate()

    def _record(self, blocks: list[AdcBlock]) -> None:
        for b in blocks:
            frame = wire.encode_block(wire.ADC, b.card, self._rate, b.cycle, b.gps_ns, b.counts)
            self._writer.add_message(self._channels[b.card], log_time=b.gps_ns, publish_time=b.gps_ns,
                                     data=frame, sequence=self.sets)
        self.sets += 1

    def read_adc(self, timeout: float) -> list[AdcBlock]:
        """The inner driver's next ADC set, recorded."""
        blocks = self.driver.read_adc(timeout)
        self._record(blocks)
        return blocks

    def _deliver_to(self, on_set, on_lost=None):
        """As the inner driver's ``deliver_to``, each set the model ran recorded."""
        if on_set is None:
            self.driver.deliver_to(None)
            return

        def recorded(blocks):
            ran = on_set(blocks)
            if ran:
                self._record(blocks)
            return ran

        self.driver.deliver_to(recorded, on_lost)

    def write_dac(self, blocks) -> None:
        """To the inner driver."""
        self.driver.write_dac(blocks)

    def deactivate(self):
        """Deactivate the inner driver."""
        self.driver.deactivate()

    def close(self):
        """Finish the recording, then close the inner driver."""
        try:
            if self._writer is not None:
                self._writer.finish()
                self._file.close()
                self._writer = None
        finally:
            self.driver.close()


class ReplayCards:
    """The ADC sets of a card recording, as a card driver.

    Parameters
    ----------
    path : str or pathlib.Path
        A card recording (:class:`RecordingCards`).

    Raises
    ------
    ValueError
        Not a card recording, or a malformed one: the message names the file
        and, for a frame, its topic and place in the file.
    """

    #: sets come as fast as they are asked for: no wall-clock deadline
    paced = False

    def __init__(self, path):
        self.path = Path(path)
        self.dac_written = 0
        self.dac_refused = 0
        self._sets: list[list[AdcBlock]] = []
        self._next = 0
        self._expect: int | None = None
        self._load()

    def _load(self) -> None:
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                meta = next((m.metadata for m in reader.iter_metadata() if m.name == METADATA_NAME), None)
                if meta is None:
                    raise ValueError(f"{self.path}: not a card recording (no {METADATA_NAME} metadata)")
                self.ifo = meta["ifo"]
                info = json.loads(meta["info"])
                self.host, self.rate, self.block = info["host"], int(info["rate"]), int(info["block"])
                self.adc_specs = [CardSpec("adc", int(c["index"]), c["model"], int(c["channels"]),
                                           int(c["bits"]), int(c["rate"]), int(c.get("fraction_bits", 0)))
                                  for c in info["adc"]]
                self.dac_specs = [CardSpec("dac", int(c["index"]), c["model"], int(c["channels"]),
                                           int(c["bits"]), int(c["rate"])) for c in info["dac"]]
                self._read_frames(reader)
        except (KeyError, json.JSONDecodeError) as exc:
            raise ValueError(f"{self.path}: malformed {METADATA_NAME} metadata: {exc!r}") from None
        except OSError as exc:
            raise ValueError(f"{self.path}: cannot read the card recording: {exc}") from None

    def _read_frames(self, reader) -> None:
        cards = {s.index: s for s in self.adc_specs}
        where = wire.card_key(self.ifo, self.host, "adc")
        by_cycle: dict[int, dict[int, AdcBlock]] = {}
        for k, (_, channel, message) in enumerate(reader.iter_messages(log_time_order=False)):
            try:
                blk = wire.decode_card_block(message.data, wire.ADC, where, cards, self.block)
            except (BadBlock, wire.ProtocolMismatch) as exc:
                raise ValueError(f"{self.path}: message {k} ({channel.topic}): {exc}") from None
            by_cycle.setdefault(blk.cycle, {})[blk.card] = AdcBlock(blk.card, blk.cycle, blk.gps_ns, blk.data)
        for cycle in sorted(by_cycle):
            got = by_cycle[cycle]
            if got.keys() != cards.keys():
                raise ValueError(f"{self.path}: the set at card cycle {cycle} has ADC cards {sorted(got)}, "
                                 f"expected {sorted(cards)}")
            self._sets.append([got[s.index] for s in self.adc_specs])

    @property
    def sets(self) -> int:
        """ADC sets in the recording."""
        return len(self._sets)

    def configure(self):
        """The recorded card set's specs."""
        return self.adc_specs, self.dac_specs

    def activate(self):
        """Start from the recording's first set."""
        self._next = 0

    def read_adc(self, timeout: float) -> list[AdcBlock]:
        """The next recorded set.

        Raises
        ------
        ReplayEnded
            After the last set.
        """
        if self._next >= len(self._sets):
            raise ReplayEnded(f"{self.path}: all {len(self._sets)} ADC sets replayed")
        blocks = self._sets[self._next]
        self._next += 1
        self._expect = blocks[0].cycle
        return blocks

    def write_dac(self, blocks) -> None:
        """Take a DAC set (nothing is driven); one for another cycle than the last set read is refused.

        Raises
        ------
        drivers.base.BadBlock
            A block's cycle is not that of the ADC set it answers.
        """
        for b in blocks:
            if b.cycle != self._expect:
                self.dac_refused += 1
                raise BadBlock(f"replay of {self.path}: DAC{b.card} block at card cycle {b.cycle}, "
                               f"expected {self._expect} (the cycle of the ADC set it answers)")
        self.dac_written += 1

    def deactivate(self):
        """Nothing to release."""

    def close(self):
        """Nothing to release (the file was read whole)."""

