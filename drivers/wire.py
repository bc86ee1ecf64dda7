"""The gemini-rts wire protocol: key expressions and message formats.

This module is the executable form of ``docs/protocol.md``; the page is the
reference (a hardware bridge is written from it alone), this module is what
the project's own processes use. It does no I/O: it builds key expressions
and turns messages into bytes and back.

Two families of messages travel over Zenoh:

* **Sample blocks** (ADC, DAC, test-point, IPC): a fixed 40-byte
  little-endian header followed by the samples, sample-major
  (``samples x channels``), little-endian.
* **Requests, replies and readbacks**: UTF-8 JSON objects that all carry the
  protocol version in ``"v"``.

A peer whose *major* version differs is incompatible; minor versions only add
optional things and are accepted.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
import orjson

from drivers.base import BadBlock

#: Protocol version (major, minor) spoken by this implementation.
VERSION = (1, 0)
#: The version as written in JSON messages and error texts.
VERSION_STR = f"{VERSION[0]}.{VERSION[1]}"

MAGIC = b"RTSB"
HEADER = struct.Struct("<4sBBBBHHIIIQq")
HEADER_SIZE = HEADER.size  # 40

#: Block kinds (header byte 6).
ADC, DAC, TESTPOINT, IPC = 1, 2, 3, 4
KIND_NAMES = {ADC: "ADC", DAC: "DAC", TESTPOINT: "test point", IPC: "IPC"}

#: Data type codes (header byte 7): the LIGO DAQ datatype numbers.
DTYPES = {
    1: np.dtype("<i2"),
    2: np.dtype("<i4"),
    3: np.dtype("<i8"),
    4: np.dtype("<f4"),
    5: np.dtype("<f8"),
    7: np.dtype("<u4"),
}
DTYPE_CODES = {dt: code for code, dt in DTYPES.items()}


class ProtocolMismatch(RuntimeError):
    """A peer speaks an incompatible major version of the protocol."""


def version_error(theirs: str, who: str = "peer") -> str:
    """Return the refusal text for an incompatible peer, naming both versions.

    Parameters
    ----------
    theirs : str
        The version the peer announced, e.g. ``"2.0"``.
    who : str
        How to call the peer in the message.
    """
    return (
        f"incompatible protocol: {who} speaks rts-wire {theirs}, "
        f"this side speaks rts-wire {VERSION_STR} (major versions must match)"
    )


def compatible(version: str | None) -> bool:
    """True if a ``"major.minor"`` version string is compatible with :data:`VERSION`."""
    if not isinstance(version, str):
        return False
    major, _, _ = version.partition(".")
    return major.isdigit() and int(major) == VERSION[0]


# ---------------------------------------------------------------- key expressions


def card_key(ifo: str, host: str, leaf: str) -> str:
    """Key expression under one card host: ``rts/<ifo>/cards/<host>/<leaf>``.

    Parameters
    ----------
    ifo : str
        Interferometer (site) prefix, e.g. ``"X1"``.
    host : str
        Name of the card set (one I/O chassis), e.g. ``"P1"``.
    leaf : str
        ``"info"``, ``"alive"``, ``"runner"``, ``"adc/<n>"``, ``"dac/<n>"``,
        ``"adc/*"``, ``"dac/*"``.
    """
    return f"rts/{ifo}/cards/{host}/{leaf}"


def model_key(ifo: str, model: str, leaf: str) -> str:
    """Key expression under one model daemon: ``rts/<ifo>/models/<model>/<leaf>``.

    ``leaf`` is one of ``"alive"``, ``"ch/get"``, ``"ch/put"``, ``"ch/list"``,
    ``"ch/tp"``, ``"rb"`` or ``"tp/<CHANNEL>"``.
    """
    return f"rts/{ifo}/models/{model}/{leaf}"


def ipc_key(ifo: str, name: str) -> str:
    """Key expression of one IPC signal: ``rts/<ifo>/ipc/<name>``."""
    return f"rts/{ifo}/ipc/{name}"


# ---------------------------------------------------------------- sample blocks


@dataclass
class Block:
    """A decoded sample block.

    Parameters
    ----------
    kind : int
        :data:`ADC`, :data:`DAC`, :data:`TESTPOINT` or :data:`IPC`.
    card : int
        Card index (ADC/DAC), 0 for test points and IPC.
    rate : int
        Sample rate of the data, Hz.
    cycle : int
        Cycle count (at ``rate``) of the first sample since the GPS epoch.
    gps_ns : int
        GPS time of the first sample, nanoseconds.
    data : numpy.ndarray
        Shape (samples, channels), native byte order.
    version : tuple of int
        The (major, minor) version the sender wrote.
    """

    kind: int
    card: int
    rate: int
    cycle: int
    gps_ns: int
    data: np.ndarray
    version: tuple[int, int] = VERSION


def encode_block(
    kind: int, card: int, rate: int, cycle: int, gps_ns: int, data: np.ndarray
) -> bytes:
    """Serialise a sample block.

    Parameters
    ----------
    kind : int
        :data:`ADC`, :data:`DAC`, :data:`TESTPOINT` or :data:`IPC`.
    card : int
        Card index, 0..65535.
    rate : int
        Sample rate, Hz.
    cycle : int
        Cycle count of the first sample (unsigned 64-bit).
    gps_ns : int
        GPS time of the first sample, ns (signed 64-bit).
    data : numpy.ndarray
        2-D (samples, channels) of one of the :data:`DTYPES`; 1-D arrays are
        taken as one channel.

    Returns
    -------
    bytes
        40-byte header followed by the little-endian samples.
    """
    arr = np.asarray(data)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"block data must be 2-D (samples, channels), got shape {arr.shape}")
    le = arr.dtype.newbyteorder("<")
    if le not in DTYPE_CODES:
        raise ValueError(f"block dtype {arr.dtype} is not one of {sorted(str(d) for d in DTYPE_CODES)}")
    samples, channels = arr.shape
    head = HEADER.pack(
        MAGIC, VERSION[0], VERSION[1], kind, DTYPE_CODES[le], card, HEADER_SIZE,
        samples, channels, rate, cycle, gps_ns,
    )
    return head + np.ascontiguousarray(arr, dtype=le).tobytes()


def decode_block(payload: bytes | memoryview, expect_kind: int | None = None) -> Block:
    """Parse a sample block, checking every header field.

    Parameters
    ----------
    payload : bytes
        The whole message.
    expect_kind : int, optional
        If given, a block of another kind is refused.

    Returns
    -------
    Block

    Raises
    ------
    ProtocolMismatch
        The sender's major version differs (the message names both).
    drivers.base.BadBlock
        Anything else malformed: short message, wrong magic, unknown kind or
        data type, a length that does not match the counts.
    """
    buf = memoryview(payload)
    if len(buf) < HEADER_SIZE:
        raise BadBlock(f"block of {len(buf)} bytes is shorter than the {HEADER_SIZE}-byte header")
    (magic, major, minor, kind, dcode, card, hsize, samples, channels, rate, cycle,
     gps_ns) = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise BadBlock(f"block magic {bytes(magic)!r}, expected {MAGIC!r}")
    if major != VERSION[0]:
        raise ProtocolMismatch(version_error(f"{major}.{minor}", "sender of this block"))
    if kind not in KIND_NAMES:
        raise BadBlock(f"block kind {kind} unknown, expected one of {sorted(KIND_NAMES)}")
    if expect_kind is not None and kind != expect_kind:
        raise BadBlock(f"{KIND_NAMES[kind]} block where a {KIND_NAMES[expect_kind]} block was expected")
    if dcode not in DTYPES:
        raise BadBlock(f"block data type code {dcode} unknown, expected one of {sorted(DTYPES)}")
    if hsize < HEADER_SIZE:
        raise BadBlock(f"header size field {hsize} is less than {HEADER_SIZE}")
    dtype = DTYPES[dcode]
    want = hsize + samples * channels * dtype.itemsize
    if len(buf) != want:
        raise BadBlock(
            f"block of {len(buf)} bytes, but its header announces {samples} samples x "
            f"{channels} channels of {dtype.name} after a {hsize}-byte header ({want} bytes)"
        )
    if samples == 0 or channels == 0:
        raise BadBlock(f"empty block ({samples} samples x {channels} channels)")
    if rate == 0:
        raise BadBlock("block rate is 0 Hz")
    data = np.frombuffer(buf, dtype=dtype, offset=hsize).reshape(samples, channels)
    return Block(kind, card, rate, cycle, gps_ns, data.astype(dtype.newbyteorder("="), copy=True),
                 (major, minor))


def decode_card_block(payload: bytes | memoryview, kind: int, where: str, cards: dict,
                      samples: int) -> Block:
    """Parse an ADC or DAC block and check it against the card set it is meant for.

    Parameters
    ----------
    payload : bytes
        The whole message.
    kind : int
        `ADC` or `DAC`.
    where : str
        The key the block came under, without the card (for error texts).
    cards : dict
        The card set's `drivers.base.CardSpec` by card index.
    samples : int
        Samples per block (the model's cycles per block).

    Returns
    -------
    Block

    Raises
    ------
    ProtocolMismatch, drivers.base.BadBlock
        As `decode_block`; BadBlock also for a card that does not exist or a
        block that is not ``samples x channels`` integer counts.
    """
    blk = decode_block(payload, kind)
    spec = cards.get(blk.card)
    if spec is None:
        raise BadBlock(f"{where}: {KIND_NAMES[kind]} card {blk.card} does not exist "
                       f"(cards {sorted(cards)})")
    if blk.data.shape != (samples, spec.channels):
        raise BadBlock(f"{where}/{blk.card}: block of shape {blk.data.shape}, expected "
                       f"({samples}, {spec.channels})")
    if blk.data.dtype.kind not in "iu":
        raise BadBlock(f"{where}/{blk.card}: {KIND_NAMES[kind]} counts of type "
                       f"{blk.data.dtype}, expected integers")
    return blk


def cycle_to_gps_ns(cycle: int, rate: int) -> int:
    """GPS nanoseconds of a cycle count at ``rate`` Hz (exact integer arithmetic)."""
    return cycle * 1_000_000_000 // rate


# ---------------------------------------------------------------- JSON messages


def encode_json(obj: dict[str, Any]) -> bytes:
    """Serialise a request, reply or readback, stamping the protocol version."""
    return json.dumps({"v": VERSION_STR, **obj}, separators=(",", ":"), allow_nan=False).encode()


def decode_json(payload: bytes | memoryview | None, what: str = "message") -> dict[str, Any]:
    """Parse a JSON message and check its version.

    Parameters
    ----------
    payload : bytes
        The message; an empty payload is an empty request (``{}``) at this
        side's version.
    what : str
        Names the message in error texts, e.g. ``"put request"``.

    Raises
    ------
    ProtocolMismatch
        The ``"v"`` field is absent or of another major version.
    ValueError
        Not UTF-8 JSON, or not an object.
    """
    raw = bytes(payload) if payload is not None else b""
    if not raw:
        return {"v": VERSION_STR}
    try:
        obj = json.loads(raw.decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{what} is not UTF-8 JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise ValueError(f"{what} must be a JSON object, got {type(obj).__name__}")
    if not compatible(obj.get("v")):
        raise ProtocolMismatch(version_error(str(obj.get("v", "<none>")), f"sender of this {what}"))
    return obj


def decode_refusal(payload: bytes, key: str) -> dict[str, Any]:
    """The ``{"error", ...}`` of an error reply on ``key``.

    A refusal from a daemon or card host is JSON; an error reply that is not
    comes from Zenoh itself (a query that timed out before the queryable
    answered, say), and is returned as ``{"error": "<key>: <its text>"}``.

    Raises
    ------
    ProtocolMismatch
        A JSON refusal of another major version.
    """
    try:
        return decode_json(payload, f"refusal from {key}")
    except ProtocolMismatch:
        raise
    except ValueError:
        text = bytes(payload).decode(errors="replace").strip() or "error reply without text"
        return {"error": f"{key}: no answer ({text})"}


def card_set_info(
    host: str, rate: int, block: int, clock: str, adc: list[dict], dac: list[dict]
) -> dict[str, Any]:
    """The reply to ``cards/<host>/info``: what a runner needs to configure itself.

    Parameters
    ----------
    host : str
        Card set name.
    rate : int
        Card sample rate, Hz.
    block : int
        Samples per block.
    clock : {"realtime", "lockstep"}
    adc, dac : list of dict
        One ``{"index", "model", "channels", "bits", "rate"[, "fraction_bits"]}`` per card.
    """
    return {"host": host, "rate": rate, "block": block, "clock": clock, "adc": adc, "dac": dac}


def readback_message(gps_ns: int | None, values: dict[str, Any]) -> bytes:
    """The 16 Hz slow readback publication: ``{"v", "gps_ns", "values"}``.

    Encoded by orjson: for a thousand records the standard library's encoder
    takes a third of a millisecond warm, and several in a busy daemon, all
    that time holding the GIL against the cycle thread; orjson takes a
    fifteenth of it. The message is the same JSON. Values orjson would write
    as null (NaN, infinity; None) take the standard encoder, which refuses
    NaN and infinity as :func:`encode_json` does.

    Raises
    ------
    ValueError
        A value is NaN or infinite (the protocol's ``"nan"`` strings are the
        caller's to make).
    TypeError
        A value is not a number, a string, None or a NumPy scalar.
    """
    try:
        body = orjson.dumps(values, option=orjson.OPT_SERIALIZE_NUMPY)
    except orjson.JSONEncodeError as exc:
        raise TypeError(f"readback values: {exc}") from None
    if b"null" in body:   # or a string holding "null": the standard path is as right
        plain = {k: v.item() if isinstance(v, np.generic) else v for k, v in values.items()}
        return encode_json({"gps_ns": gps_ns, "values": plain})
    head = b'{"v":"%s","gps_ns":%s,"values":' % (VERSION_STR.encode(),
                                                  b"null" if gps_ns is None else b"%d" % gps_ns)
    return head + body + b"}"


def ipc_sync_words(cycle0: int, n: int, rate: int) -> np.ndarray:
    """The RCG's IPC sync words of ``n`` cycles from ``cycle0`` at ``rate`` Hz.

    GPS seconds << 32 | the 65536 Hz cycle within that second (int64); a
    receiver compares them with the words it expects.
    """
    c = np.arange(cycle0, cycle0 + n, dtype=np.int64)
    sec, rem = np.divmod(c, rate)
    return (sec << 32) | (rem * 65536 // rate)
