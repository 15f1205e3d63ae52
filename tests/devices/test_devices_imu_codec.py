"""IMU framings round trip: what the simulator encodes is what the master decodes."""

from __future__ import annotations

import math

import pytest

from crawlerbench.config import load_profile
from crawlerbench.config.profile import ImuFraming
from crawlerbench.devices.imu_codec import ImuDecoder, crc16_modbus, encode_rate


def _framing(**kw: object) -> ImuFraming:
    base = load_profile().doc.can.imu.model_dump()
    base.update(kw)
    return ImuFraming.model_validate(base)


def _roundtrip(framing: ImuFraming, rate: float, t_s: float = 1.234) -> float | None:
    dec = ImuDecoder(framing)
    out = None
    for can_id, data in encode_rate(framing, rate, t_s):
        assert len(data) <= 8
        got = dec.feed(can_id, data, t_s)
        if got is not None:
            out = got
    return out


@pytest.mark.parametrize("rate", [0.0, 0.1234, -0.5, 2.0])
def test_default_profile_framing_round_trips_within_resolution(rate: float) -> None:
    f = load_profile().doc.can.imu
    assert f.kind == "canopen-tpdo" and f.can_id == 0x180 + 120
    got = _roundtrip(f, rate)
    assert got is not None and abs(got - rate) <= f.scale / 2 + 1e-12


@pytest.mark.parametrize(
    "kw",
    [
        {"kind": "raw", "can_id": 0x321, "byte_offset": 2, "dtype": "int32", "scale": 1e-6},
        {"kind": "raw", "can_id": 0x10, "byte_offset": 4, "dtype": "float32", "scale": 1.0, "unit": "deg_s"},
        {"kind": "canopen-tpdo", "dtype": "int16", "scale": 0.01, "unit": "deg_s", "sign": -1, "bias_rad_s": 0.02},
        {"kind": "easyprofile", "can_id": 0x78, "axis": 0, "sign": -1, "bias_rad_s": 0.003},
        {"kind": "easyprofile", "can_id": 0x78, "axis": 2},
    ],
)
def test_every_framing_round_trips(kw: dict) -> None:
    f = _framing(**kw)
    for rate in (-1.0, -0.01, 0.0, 0.3):
        got = _roundtrip(f, rate)
        tol = math.radians(f.scale) if f.unit == "deg_s" and f.dtype != "float32" else f.scale
        assert got is not None and abs(got - rate) <= tol / 2 + 1e-6, (kw, rate, got)


def test_raw_value_layout_is_little_endian_at_offset() -> None:
    f = _framing(kind="raw", can_id=0x200, byte_offset=3, dtype="int16", scale=1e-3)
    [(can_id, data)] = encode_rate(f, 0.258, 0.0)
    assert can_id == 0x200 and len(data) == 8
    assert int.from_bytes(data[3:5], "little", signed=True) == 258


def test_sign_and_bias_are_applied_by_decoder() -> None:
    f = _framing(sign=-1, bias_rad_s=0.1, scale=1e-3)
    # a frame carrying +0.5 rad/s raw decodes to -0.5 - 0.1
    data = bytes(4) + (500).to_bytes(2, "little", signed=True)
    assert ImuDecoder(f).feed(f.can_id, data, 0.0) == pytest.approx(-0.6)


def test_frames_of_other_ids_and_short_frames_are_ignored() -> None:
    f = _framing()
    dec = ImuDecoder(f)
    assert dec.feed(0x185, bytes(8), 0.0) is None
    assert dec.feed(f.can_id, bytes(3), 0.0) is None
    assert dec.samples == 0


def test_easyprofile_spans_frames_and_resyncs_after_garbage_and_bad_crc() -> None:
    f = _framing(kind="easyprofile", can_id=0x78, axis=1)
    frames = encode_rate(f, 0.42, 5.0)
    assert len(frames) > 1 and frames[0][1][:2] == b"\xaa\x55"
    dec = ImuDecoder(f)
    # garbage, then a corrupted packet (one payload byte flipped), then a good one
    assert dec.feed(0x78, b"\x01\xaa\x02\x55", 0.0) is None
    bad = b"".join(d for _, d in frames)
    bad = bad[:10] + bytes([bad[10] ^ 0xFF]) + bad[11:]
    for i in range(0, len(bad), 8):
        assert dec.feed(0x78, bad[i : i + 8], 0.0) is None
    assert dec.crc_errors >= 1
    results = [dec.feed(i, d, 1.0) for i, d in frames]
    assert results[:-1] == [None] * (len(frames) - 1)
    assert results[-1] == pytest.approx(0.42, abs=1e-6)
    assert dec.last_sensor_time_us == 5_000_000


def test_crc16_modbus_known_vector() -> None:
    assert crc16_modbus(b"123456789") == 0x4B37
