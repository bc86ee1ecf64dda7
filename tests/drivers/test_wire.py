"""The wire format: round trips, and every malformed header refused with its reason."""

import json
import struct

import numpy as np
import pytest

from drivers import wire
from drivers.base import BadBlock


def _block(counts=None, **kw):
    counts = np.arange(12, dtype=np.int32).reshape(4, 3) - 6 if counts is None else counts
    args = dict(kind=wire.ADC, card=1, rate=16384, cycle=123456789012, gps_ns=1_400_000_000_5, data=counts)
    args.update(kw)
    return wire.encode_block(**args)


def test_header_layout_is_the_documented_one():
    msg = _block()
    assert wire.HEADER_SIZE == 40
    magic, major, minor, kind, dcode, card, hsize, n, ch, rate, cycle, gps = struct.unpack_from(
        "<4sBBBBHHIIIQq", msg)
    assert (magic, major, minor, kind, dcode, card, hsize) == (b"RTSB", 1, 0, 1, 2, 1, 40)
    assert (n, ch, rate, cycle, gps) == (4, 3, 16384, 123456789012, 1_400_000_000_5)
    # counts little-endian, sample-major
    assert struct.unpack_from("<3i", msg, 40) == (-6, -5, -4)
    assert len(msg) == 40 + 12 * 4


@pytest.mark.parametrize("dtype", ["<i2", "<i4", "<i8", "<f4", "<f8", "<u4", ">i4"])
def test_round_trip_every_dtype(dtype):
    data = (np.arange(10).reshape(5, 2) * 3 - 7).astype(dtype) if dtype != "<u4" else np.arange(10, dtype=dtype).reshape(5, 2)
    blk = wire.decode_block(_block(counts=data, kind=wire.TESTPOINT))
    assert blk.kind == wire.TESTPOINT and blk.card == 1 and blk.cycle == 123456789012
    np.testing.assert_array_equal(blk.data, data)
    assert blk.data.dtype.isnative


def test_one_dimensional_data_is_one_channel():
    blk = wire.decode_block(_block(counts=np.linspace(0, 1, 7)))
    assert blk.data.shape == (7, 1)


def test_gps_from_cycle_is_exact():
    # 65536 Hz: one cycle is 15258.789... ns; integer floor, no float rounding
    assert wire.cycle_to_gps_ns(65536 * 1_400_000_000 + 1, 65536) == 1_400_000_000 * 10**9 + 15258


@pytest.mark.parametrize("mangle, reason", [
    (lambda m: m[:30], "shorter than the 40-byte header"),
    (lambda m: b"XXXX" + m[4:], "magic"),
    (lambda m: m[:6] + b"\x09" + m[7:], "kind 9 unknown"),
    (lambda m: m[:7] + b"\x06" + m[8:], "data type code 6 unknown"),
    (lambda m: m[:-1], "header announces 4 samples x 3 channels"),
    (lambda m: m + b"\0\0\0\0", "header announces 4 samples x 3 channels"),
    (lambda m: m[:10] + struct.pack("<H", 12) + m[12:], "header size field 12"),
])
def test_malformed_blocks_are_refused_with_reason(mangle, reason):
    with pytest.raises(BadBlock, match=reason):
        wire.decode_block(mangle(_block()))


def test_wrong_kind_refused():
    with pytest.raises(BadBlock, match="DAC block where a ADC block was expected"):
        wire.decode_block(_block(kind=wire.DAC), wire.ADC)


def test_incompatible_major_version_names_both():
    msg = bytearray(_block())
    msg[4] = 2
    with pytest.raises(wire.ProtocolMismatch, match=r"speaks rts-wire 2\.0, this side speaks rts-wire 1\.0"):
        wire.decode_block(bytes(msg))


def test_newer_minor_version_accepted():
    msg = bytearray(_block())
    msg[5] = 7
    blk = wire.decode_block(bytes(msg))
    assert blk.version == (1, 7)


def test_json_messages_carry_and_check_version():
    raw = wire.encode_json({"name": "X1:ISI-P1_GAIN", "value": 1.5})
    assert wire.decode_json(raw) == {"v": "1.0", "name": "X1:ISI-P1_GAIN", "value": 1.5}
    assert wire.decode_json(b'{"v": "1.3", "x": 1}')["x"] == 1
    with pytest.raises(wire.ProtocolMismatch, match=r"rts-wire 0\.9.*rts-wire 1\.0"):
        wire.decode_json(b'{"v": "0.9"}', "put request")
    with pytest.raises(wire.ProtocolMismatch, match="<none>"):
        wire.decode_json(b'{"x": 1}')
    with pytest.raises(ValueError, match="not UTF-8 JSON"):
        wire.decode_json(b"{nope", "get request")
    with pytest.raises(ValueError, match="JSON object"):
        wire.decode_json(b"[1]")
    with pytest.raises(ValueError):
        wire.encode_json({"value": float("nan")})



def test_readbacks_encode_as_the_standard_encoder_would():
    values = {"X1:ISI-P1_GAIN": 1.5, "X1:ISI-P1_SWSTAT": 4, "X1:ISI-P1_SWSTR": "IN,OT",
              "X1:ISI-P1_OUT16": np.float64(-2.5e-12), "X1:ISI-P1_SW1S": np.int64(1 << 40),
              "X1:ISI-P1_Name00": "null and void", "X1:ISI-P1_X": 0.1 + 0.2}
    plain = {k: v.item() if isinstance(v, np.generic) else v for k, v in values.items()}
    for gps in (1_400_000_000_123_456_789, None):
        msg = wire.readback_message(gps, values)
        assert json.loads(msg) == json.loads(wire.encode_json({"gps_ns": gps, "values": plain}))
        assert wire.decode_json(msg)["values"]["X1:ISI-P1_X"] == 0.1 + 0.2   # float64 round trip
    with pytest.raises(ValueError):              # as encode_json: NaN is the caller's to spell
        wire.readback_message(1, {"X1:ISI-P1_GAIN": float("nan")})
    with pytest.raises(ValueError):
        wire.readback_message(1, {"X1:ISI-P1_GAIN": np.float64("inf")})
    assert json.loads(wire.readback_message(1, {"X1:A-B": None}))["values"] == {"X1:A-B": None}
    with pytest.raises(TypeError):
        wire.readback_message(1, {"X1:A-B": object()})

def test_key_expressions():
    assert wire.card_key("X1", "P1", "adc/0") == "rts/X1/cards/P1/adc/0"
    assert wire.model_key("X1", "x1isip1", "ch/put") == "rts/X1/models/x1isip1/ch/put"
    assert wire.ipc_key("X1", "P1_SPI_X") == "rts/X1/ipc/P1_SPI_X"


def test_the_protocol_page_describes_this_header():
    """docs/protocol.md's header table is the header wire.py packs: offsets, sizes, types,
    and the kind and data-type codes."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    rows = re.findall(r"^\| (\d+) \| (\d+|\.\.\.) \| (\w*) \| (.+?) \|$", text, re.M)
    fmt = {"bytes": "4s", "u8": "B", "u16": "H", "u32": "I", "u64": "Q", "i64": "q"}
    header = [(int(o), int(sz), t) for o, sz, t, _ in rows if sz != "..."]
    offset = 0
    for o, size, _ in header:
        assert o == offset
        offset += size
    assert offset == wire.HEADER_SIZE
    assert "<" + "".join(fmt[t] for _, _, t in header) == wire.HEADER.format
    fields = {int(o): f for o, _, _, f in rows}
    kinds = dict((int(k), v.strip()) for k, v in re.findall(r"(\d) ([A-Za-z ]+?)(?:,|$)",
                                                              fields[6].split(":", 1)[1]))
    assert {k: v.lower() for k, v in kinds.items()} == {k: v.lower() for k, v in wire.KIND_NAMES.items()}
    codes = dict((int(k), v) for k, v in re.findall(r"(\d) (\w+)", fields[7].split(":", 1)[1]))
    assert codes == {k: d.name for k, d in wire.DTYPES.items()}


def test_refusals_are_json_and_zenoh_errors_are_named():
    refused = wire.decode_refusal(wire.encode_json({"error": "read-only", "channel": "X1:A-B"}), "k")
    assert (refused["error"], refused["channel"]) == ("read-only", "X1:A-B")
    assert wire.decode_refusal(b"Timeout", "rts/X1/models/m/ch/list") == {
        "error": "rts/X1/models/m/ch/list: no answer (Timeout)"}
    with pytest.raises(wire.ProtocolMismatch):
        wire.decode_refusal(b'{"v": "2.0", "error": "x"}', "k")
