"""The IMU's crawler rate on the wire: one encoder and one decoder per framing named in the profile.

The real sensor's CAN framing is unknown (docs/can.md), so the profile picks one of three framings and
the simulator encodes exactly what the master decodes:

- ``canopen-tpdo``: a CANopen-style PDO at ``can_id`` (default 0x180 + 120), the value at
  ``byte_offset`` as ``dtype`` in ``byte_order`` (little-endian, as CANopen; big-endian for sensors
  that send network order); the frame is as long as it needs to be.
- ``raw``: the same value layout in an 8-byte frame at any ``can_id``.
- ``easyprofile``: SYD Dynamics' serial packet (0xAA 0x55, length, 4-byte header
  cmd:7|qos:3|from:11|to:11, payload, CRC16/Modbus) chopped into 8-byte frames at ``can_id``; object
  41 carries timestamp µs + float32 gyro[3] rad/s + acc[3] + mag[3]; ``axis`` picks the gyro axis.

Conversion (decoder): rate_rad_s = sign · to_rad(raw · scale) − bias_rad_s, where ``scale`` and
``unit`` apply to the integer/float framings and EasyProfile is rad/s by definition (scale 1).
The encoder is the exact inverse, so a biased sensor is simulated by the profile's bias.
"""

from __future__ import annotations

import math
import struct

from ..config.profile import ImuFraming

EP_SYNC = b"\xaa\x55"
EP_CMD_RAW_GYRO_ACC_MAG = 41
EP_HEADER_BYTES = 4
EP_RAW_GYRO_ACC_MAG_PAYLOAD = struct.Struct("<I3f3f3f")  # timestamp µs, gyro rad/s, acc, mag
EP_MAX_PACKET_BYTES = 2 + 1 + 255 + 2

_DTYPES: dict[str, tuple[str, int, bool]] = {  # struct code, size, is integer
    "int16": ("<h", 2, True),
    "int32": ("<i", 4, True),
    "float32": ("<f", 4, False),
}


def crc16_modbus(data: bytes) -> int:
    """CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF), as EasyProfile uses."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def ep_header(cmd: int, qos: int, from_id: int, to_id: int) -> int:
    """Pack the EasyProfile header word: cmd in bits 0..6, qos 7..9, from 10..20, to 21..31."""
    return (cmd & 0x7F) | ((qos & 0x7) << 7) | ((from_id & 0x7FF) << 10) | ((to_id & 0x7FF) << 21)


def ep_packet(cmd: int, payload: bytes, from_id: int = 120, to_id: int = 0, qos: int = 0) -> bytes:
    """One EasyProfile packet; the length byte counts header + payload, the CRC covers them too."""
    body = struct.pack("<I", ep_header(cmd, qos, from_id, to_id)) + payload
    if len(body) > 255:
        raise ValueError(f"EasyProfile body of {len(body)} bytes exceeds the 255-byte length field")
    return EP_SYNC + bytes([len(body)]) + body + struct.pack("<H", crc16_modbus(body))


def _to_unit(rate_rad_s: float, unit: str) -> float:
    return math.degrees(rate_rad_s) if unit == "deg_s" else rate_rad_s


def value_struct(dtype: str, byte_order: str = "little") -> struct.Struct:
    """The struct of one value: ``dtype`` in ``byte_order``."""
    return struct.Struct(("<" if byte_order == "little" else ">") + _DTYPES[dtype][0][1:])


def _value_bytes(framing: ImuFraming, rate_rad_s: float) -> bytes:
    _code, _size, is_int = _DTYPES[framing.dtype]
    code = value_struct(framing.dtype, framing.byte_order).format
    raw = _to_unit(framing.sign * (rate_rad_s + framing.bias_rad_s), framing.unit) / framing.scale
    if is_int:
        bits = 16 if framing.dtype == "int16" else 32
        lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
        return struct.pack(code, max(lo, min(hi, round(raw))))
    return struct.pack(code, raw)


def encode_rate(framing: ImuFraming, rate_rad_s: float, t_s: float, from_id: int = 120) -> list[tuple[int, bytes]]:
    """The CAN frames (id, data) one IMU sample of ``rate_rad_s`` at time ``t_s`` produces."""
    if framing.kind in ("canopen-tpdo", "raw"):
        size = _DTYPES[framing.dtype][1]
        length = max(framing.byte_offset + size, 8 if framing.kind == "raw" else 0)
        if framing.byte_offset + size > 8:
            raise ValueError(f"imu.byte_offset {framing.byte_offset} + {framing.dtype} does not fit 8 bytes")
        data = bytearray(length)
        data[framing.byte_offset : framing.byte_offset + size] = _value_bytes(framing, rate_rad_s)
        return [(framing.can_id, bytes(data))]
    gyro = [0.0, 0.0, 0.0]
    gyro[framing.axis] = framing.sign * (rate_rad_s + framing.bias_rad_s)
    stamp_us = round(t_s * 1e6) & 0xFFFFFFFF
    payload = EP_RAW_GYRO_ACC_MAG_PAYLOAD.pack(stamp_us, *gyro, 0.0, 0.0, 9.81, 0.0, 0.0, 0.0)
    packet = ep_packet(EP_CMD_RAW_GYRO_ACC_MAG, payload, from_id=from_id)
    return [(framing.can_id, packet[i : i + 8]) for i in range(0, len(packet), 8)]


class ImuDecoder:
    """Turns the IMU's frames back into the crawler rate in rad/s, one sample at a time.

    ``feed`` ignores frames at other IDs, so it can sit on the bus's full frame stream. For EasyProfile
    it reassembles the byte stream, resynchronises on 0xAA 0x55 and drops packets with a bad CRC
    (counted in ``crc_errors``).
    """

    def __init__(self, framing: ImuFraming):
        self.framing = framing
        self.crc_errors = 0
        self.samples = 0
        self.last_timestamp_s: float | None = None
        self.last_sensor_time_us: int | None = None
        self._buf = bytearray()
        _code, size, is_int = _DTYPES[framing.dtype]
        self._struct = value_struct(framing.dtype, framing.byte_order)
        self._size = size
        self._is_int = is_int
        self._deg = framing.unit == "deg_s"

    def feed(self, can_id: int, data: bytes, timestamp: float) -> float | None:
        """One received frame; the rate in rad/s when it completes a sample, else None."""
        if can_id != self.framing.can_id:
            return None
        if self.framing.kind == "easyprofile":
            rate = self._feed_stream(data)
        else:
            off = self.framing.byte_offset
            if len(data) < off + self._size:
                return None
            raw = self._struct.unpack_from(data, off)[0] * self.framing.scale
            rate = self.framing.sign * (math.radians(raw) if self._deg else raw) - self.framing.bias_rad_s
        if rate is not None:
            self.samples += 1
            self.last_timestamp_s = timestamp
        return rate

    def _feed_stream(self, data: bytes) -> float | None:
        self._buf.extend(data)
        if len(self._buf) > 4 * EP_MAX_PACKET_BYTES:  # garbage without a sync: keep the tail only
            del self._buf[: len(self._buf) - EP_MAX_PACKET_BYTES]
        rate: float | None = None
        while True:
            start = self._buf.find(EP_SYNC)
            if start < 0:
                del self._buf[: max(0, len(self._buf) - 1)]  # a trailing 0xAA may begin the next sync
                return rate
            if start:
                del self._buf[:start]
            if len(self._buf) < 3:
                return rate
            n = self._buf[2]
            total = 3 + n + 2
            if len(self._buf) < total:
                return rate
            body = bytes(self._buf[3 : 3 + n])
            (crc,) = struct.unpack_from("<H", self._buf, 3 + n)
            if n < EP_HEADER_BYTES or crc != crc16_modbus(body):
                self.crc_errors += 1
                del self._buf[:2]  # not a packet start after all: resync past this 0xAA 0x55
                continue
            del self._buf[:total]
            got = self._decode_packet(body)
            if got is not None:
                rate = got
        return rate

    def _decode_packet(self, body: bytes) -> float | None:
        (header,) = struct.unpack_from("<I", body, 0)
        if header & 0x7F != EP_CMD_RAW_GYRO_ACC_MAG:
            return None
        payload = body[EP_HEADER_BYTES:]
        if len(payload) < EP_RAW_GYRO_ACC_MAG_PAYLOAD.size:
            return None
        fields = EP_RAW_GYRO_ACC_MAG_PAYLOAD.unpack_from(payload, 0)
        self.last_sensor_time_us = fields[0]
        return self.framing.sign * fields[1 + self.framing.axis] - self.framing.bias_rad_s
