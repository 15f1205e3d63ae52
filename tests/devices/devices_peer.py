"""A minimal EPOS4-like CANopen peer for the device-layer tests (not the simulator: no plant).

A canopen.LocalNode answers SDO; the peer itself subscribes to SYNC, applies the last RPDO1, runs a
CiA 402 state machine on the controlword and sends TPDO1/TPDO2 only as the master mapped them.
"""

from __future__ import annotations

import struct
import threading
import time
import uuid

import can
import canopen
from canopen.objectdictionary import ODRecord, ODVariable, datatypes

from crawlerbench.config.profile import ImuFraming
from crawlerbench.devices.imu_codec import encode_rate
from crawlerbench.protocol import cobid, pdo
from crawlerbench.protocol import objects as od

DT = {8: datatypes.UNSIGNED8, 16: datatypes.UNSIGNED16, 32: datatypes.UNSIGNED32}


def wait_until(predicate, timeout_s: float = 1.0) -> bool:
    """Frames are handled on a notifier thread: wait (polling) for their effect; False on timeout."""
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(0.005)
    return True


def unique_channel(prefix: str = "cb-dev") -> str:
    return f"{prefix}-{uuid.uuid4().hex[:10]}"


def _var(index: int, sub: int, dtype: int, value: int | None = None, name: str = "") -> ODVariable:
    v = ODVariable(name or f"x{index:04X}_{sub}", index, sub)
    v.data_type = dtype
    v.access_type = "rw"
    if value is not None:
        v.default = value
    return v


def _record(index: int, subs: dict[int, tuple[int, int | None]]) -> ODRecord:
    rec = ODRecord(f"r{index:04X}", index)
    for sub, (dtype, value) in subs.items():
        rec.add_member(_var(index, sub, dtype, value))
    return rec


def build_od(node_id: int, **overrides: int) -> canopen.ObjectDictionary:
    """An EPOS4-shaped object dictionary with the profile's default identity and scaling."""
    vals = {
        "device_type": od.DEVICE_TYPE_CIA402_SERVO, "vendor_id": od.VENDOR_MAXON, "product_code": 0x65520000,
        "revision": 0x01700000, "rated_torque": 85000, "nominal_current": 2500, "torque_constant": 34000,
        "velocity_unit": od.VELOCITY_UNIT_RPM, "increments": 4096,
    }
    vals.update(overrides)
    d = canopen.ObjectDictionary()
    u8, u16, u32, i8, i16, i32 = (datatypes.UNSIGNED8, datatypes.UNSIGNED16, datatypes.UNSIGNED32,
                                  datatypes.INTEGER8, datatypes.INTEGER16, datatypes.INTEGER32)
    d.add_object(_var(od.DEVICE_TYPE, 0, u32, vals["device_type"]))
    d.add_object(_var(od.ERROR_REGISTER, 0, u8, 0))
    d.add_object(_record(od.CONSUMER_HEARTBEAT, {0: (u8, 2), 1: (u32, 0), 2: (u32, 0)}))
    d.add_object(_var(od.PRODUCER_HEARTBEAT, 0, u16, 0))
    d.add_object(_record(od.IDENTITY, {0: (u8, 4), 1: (u32, vals["vendor_id"]), 2: (u32, vals["product_code"]),
                                       3: (u32, vals["revision"]), 4: (u32, 1234)}))
    for k in range(4):
        d.add_object(_record(od.RPDO_COMM + k, {0: (u8, 2), 1: (u32, cobid.COB_RPDO[k] + node_id), 2: (u8, 255)}))
        d.add_object(_record(od.TPDO_COMM + k, {0: (u8, 3), 1: (u32, cobid.COB_TPDO[k] + node_id), 2: (u8, 255),
                                                3: (u16, 0)}))
        for base in (od.RPDO_MAP, od.TPDO_MAP):
            d.add_object(_record(base + k, {0: (u8, 0), **{s: (u32, 0) for s in range(1, 9)}}))
    d.add_object(_record(od.AXIS_CONFIG, {0: (u8, 5), 5: (u32, vals["increments"])}))
    d.add_object(_record(od.MOTOR_DATA, {0: (u8, 5), 1: (u32, vals["nominal_current"]), 2: (u32, 6000),
                                         5: (u32, vals["torque_constant"])}))
    d.add_object(_var(od.ABORT_CONNECTION_OPTION, 0, i16, 1))
    d.add_object(_var(od.CONTROLWORD, 0, u16, 0))
    d.add_object(_var(od.STATUSWORD, 0, u16, 0x40))
    d.add_object(_var(od.MODES_OF_OPERATION, 0, i8, 0))
    d.add_object(_var(od.MODES_DISPLAY, 0, i8, 0))
    d.add_object(_var(od.POSITION_ACTUAL, 0, i32, 0))
    d.add_object(_var(od.VELOCITY_ACTUAL, 0, i32, 0))
    d.add_object(_var(od.TARGET_TORQUE, 0, i16, 0))
    d.add_object(_var(od.MOTOR_RATED_TORQUE, 0, u32, vals["rated_torque"]))
    d.add_object(_var(od.TORQUE_ACTUAL, 0, i16, 0))
    d.add_object(_var(od.SI_UNIT_VELOCITY, 0, u32, vals["velocity_unit"]))
    d.add_object(_record(od.INTERPOLATION_PERIOD, {0: (u8, 2), 1: (u8, 1), 2: (i8, -3)}))
    return d


SOD, RTSO, SO, OE, QSA, FAULT = 0x40, 0x21, 0x23, 0x27, 0x07, 0x08


class FakeEpos4:
    """The peer. ``follow_bit12``/``report_mode`` let tests break the CST confirmation on purpose."""

    def __init__(self, network: canopen.Network, node_id: int, *, velocity_rpm: int = 120,
                 position_inc: int = 8192, **overrides: int):
        self.network = network
        self.node_id = node_id
        self.node = canopen.LocalNode(node_id, build_od(node_id, **overrides))
        network.add_node(self.node)
        self.lock = threading.Lock()
        self.state = SOD
        self.controlword = 0
        self.prev_controlword = 0
        self.target_torque = 0
        self.follow_bit12 = True
        self.report_mode: int | None = None
        self.velocity_rpm = velocity_rpm
        self.position_inc = position_inc
        self.syncs = 0
        self.rpdos: list[tuple[int, int, int]] = []
        self.torques_applied: list[int] = []
        self.silent = False
        network.subscribe(cobid.COB_SYNC, self._on_sync)
        network.subscribe(cobid.COB_RPDO[0] + node_id, self._on_rpdo1)
        self.node.nmt.state = "PRE-OPERATIONAL"
        network.send_message(cobid.COB_HEARTBEAT + node_id, b"\x00")  # boot-up

    def _u(self, index: int, sub: int, fmt: str) -> int:
        return struct.unpack(fmt, self.node.get_data(index, sub))[0]

    def _pdo_enabled(self, comm: int, mapping: int, plan: tuple[pdo.MappedObject, ...]) -> bool:
        cob = self._u(comm, 1, "<I")
        if cob & 0x80000000 or self._u(comm, 2, "<B") != pdo.TRANSMISSION_SYNC_EVERY:
            return False
        n = self._u(mapping, 0, "<B")
        entries = [self._u(mapping, i, "<I") for i in range(1, n + 1)]
        return entries == [m.mapping_entry for m in plan]

    def _on_rpdo1(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self.node.nmt.state != "OPERATIONAL" or len(data) < 5:
            return
        cw, torque, mode = struct.unpack_from("<Hhb", data)
        with self.lock:
            self.rpdos.append((cw, torque, mode))
            self.controlword = cw
            self.target_torque = torque

    def mode_display(self) -> int:
        return self.report_mode if self.report_mode is not None else self._u(od.MODES_OF_OPERATION, 0, "<b")

    def inject_fault(self, code: int = 0x3210, register: int = 0x04) -> None:
        with self.lock:
            self.state = FAULT
        payload = struct.pack("<HB5s", code, register, b"\x01\x02\x00\x00\x00")
        self.network.send_message(cobid.COB_EMCY + self.node_id, payload)

    def stop_heartbeat(self) -> None:
        self.node.nmt.stop_heartbeat()

    def _step_state(self) -> None:
        cw, prev = self.controlword, self.prev_controlword
        self.prev_controlword = cw
        s = self.state
        if s == FAULT:
            if cw & 0x80 and not prev & 0x80:
                self.state = SOD
            return
        if cw & 0x80:
            return
        if not cw & 0x02:
            self.state = SOD  # disable voltage
        elif not cw & 0x04:
            self.state = QSA if s in (OE, QSA) else SOD  # quick stop
        elif cw & 0x0F == 0x06 and s in (SOD, SO, OE):
            self.state = RTSO
        elif cw & 0x0F == 0x07 and s in (RTSO, OE):
            self.state = SO
        elif cw & 0x0F == 0x0F and s == SO:
            self.state = OE

    def statusword(self) -> int:
        sw = self.state | 0x0200
        if self.state in (OE, SO, RTSO, QSA):
            sw |= 0x10  # voltage enabled
        if self.state == OE and self.follow_bit12 and self.mode_display() == od.MODE_CST:
            sw |= 0x1000
        return sw

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self.node.nmt.state != "OPERATIONAL" or self.silent:
            return
        with self.lock:
            self.syncs += 1
            self._step_state()
            torque = self.target_torque if self.state == OE else 0
            self.torques_applied.append(torque)
            sw = self.statusword()
        n = self.node_id
        if self._pdo_enabled(od.TPDO_COMM, od.TPDO_MAP, pdo.TPDO1):
            self.network.send_message(cobid.COB_TPDO[0] + n, struct.pack("<Hbh", sw, self.mode_display(), torque))
        if self._pdo_enabled(od.TPDO_COMM + 1, od.TPDO_MAP + 1, pdo.TPDO2):
            self.network.send_message(cobid.COB_TPDO[1] + n, struct.pack("<ii", self.position_inc, self.velocity_rpm))


class PeerSet:
    """Three fake drives (+ an optional IMU emitter) on their own Network sharing the test's channel."""

    def __init__(self, channel: str, node_ids: tuple[int, ...] = (5, 6, 7), imu: ImuFraming | None = None,
                 **overrides: int):
        self.network = canopen.Network(can.Bus(interface="virtual", channel=channel))
        self.network.NOTIFIER_CYCLE = 0.05
        self.network.connect()
        self.drives = {n: FakeEpos4(self.network, n, **overrides) for n in node_ids}
        self.imu = imu
        self.imu_rate_rad_s = 0.05
        self.imu_silent = False
        if imu is not None:
            self.network.subscribe(cobid.COB_SYNC, self._imu_on_sync)

    def _imu_on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if not self.imu_silent:
            self.emit_imu()

    def emit_imu(self) -> None:
        """One IMU sample in the profile's framing (the peer sends one per SYNC it receives)."""
        if self.imu is not None:
            for cid, frame in encode_rate(self.imu, self.imu_rate_rad_s, time.monotonic()):
                self.network.send_message(cid, frame)

    def send(self, can_id: int, data: bytes) -> None:
        self.network.send_message(can_id, data)

    def close(self) -> None:
        for d in self.drives.values():
            d.node.nmt.stop_heartbeat()
        self.network.disconnect()
