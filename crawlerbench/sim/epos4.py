"""A simulated maxon EPOS4 on the bus: SDO server, NMT, heartbeat, PDO engine, CiA 402, EMCY.

canopen's LocalNode provides the SDO server only (docs/can.md), so this module adds what a real drive
does around it: boot-up and NMT states, the heartbeat producer (0x1017) and consumer (0x1016, whose
timeout applies 0x6007), TPDOs sent on SYNC per transmission type from the *current* mapping, RPDOs
decoded by the current mapping (synchronous ones applied at the next SYNC), torque saturation at
±2000 ‰ and the output current limit, per-mille quantisation, and encoder values through the gears.

Threading: SDO, NMT, RPDO and SYNC handlers run on the network's notifier thread, heartbeat timing on
the plant's ticker; both take the plant lock handed in, so state changes are atomic.
"""

from __future__ import annotations

import contextlib
import functools
import math
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from canopen import LocalNode
from canopen.objectdictionary import INTEGER_TYPES, ObjectDictionary, ODVariable
from canopen.sdo import SdoAbortedError

from ..config import Profile
from ..protocol import cobid
from ..protocol import objects as eo
from ..protocol.cobid import COB_NMT
from ..protocol.nmt import (
    NMT_COMMAND_STATE,
    NMT_INITIALISING,
    NMT_OPERATIONAL,
    NMT_PRE_OPERATIONAL,
    NMT_RESET_COMMUNICATION,
    NMT_RESET_NODE,
    NMT_STATE_NAMES,
    NMT_STOPPED,
    nmt_command_for,
)
from .cia402 import Cia402, State
from .epos4_od import SUPPORTED_MODES_EPOS4, build_object_dictionary
from .wire import SimNetwork

EMCY_HEARTBEAT_LOST = 0x8130  # life guard / heartbeat error
EMCY_PDO_LENGTH = 0x8210  # PDO not processed due to length error
EMCY_ERROR_RESET = 0x0000
PDO_INVALID = 0x80000000

ABORT_VALUE_RANGE = 0x06090030
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_LENGTH = 0x06040042
ABORT_INCOMPATIBLE = 0x06040043
ABORT_VALUE_TOO_HIGH = 0x06090031
ABORT_VALUE_TOO_LOW = 0x06090032


@dataclass(frozen=True)
class DriveStatus:
    """What a test or the status line needs to know about one simulated drive, at one instant."""

    node_id: int
    drivetrain: int
    nmt_state: str
    state: State
    statusword: int
    mode_display: int
    target_torque_permille: int
    applied_torque_permille: float
    applied_torque_nm: float
    error_code: int
    silent: bool
    ramps_cut: tuple[float, ...] = ()


def _error_register_bits(code: int) -> int:
    bits = 0x01  # generic error
    top = code >> 12
    if top == 0x2:
        bits |= 0x02
    elif top == 0x3:
        bits |= 0x04
    elif top == 0x4:
        bits |= 0x08
    elif top == 0x8 and (code >> 8) == 0x81:
        bits |= 0x10
    return bits


@dataclass(frozen=True)
class _Tpdo:
    """One TPDO as configured: number 0..3, COB-ID word (bit 31 = invalid), transmission type, inhibit, map."""

    number: int
    cob: int
    trans_type: int
    inhibit_s: float
    entries: tuple[tuple[int, int, int], ...]
    # the SYNC path's precomputed encoder: one struct for the whole PDO and a value getter per mapped
    # object (None when an object is not a plain number: then the object dictionary's bytes are used)
    codec: struct.Struct | None = None
    getters: tuple[Callable[[], int], ...] = ()


@dataclass(frozen=True)
class _PdoConfig:
    """The drive's PDO objects decoded: valid RPDO COB-ID -> number, synchronous?, maps; the TPDOs."""

    rpdo_by_cob: dict[int, int]
    rpdo_sync: tuple[bool, ...]
    rpdo_maps: tuple[tuple[tuple[int, int, int], ...], ...]
    tpdos: tuple[_Tpdo, ...]


class _QuickStopRamp:
    """The drive's own speed control during a quick stop: the reference falls from the speed at the start
    to zero at the deceleration, a PI loop brakes the motor along it (gains from the free wheel's response,
    a guess: maxon's controller is tuned on the real motor). Ends at standstill once the reference is zero,
    or ``overrun_s`` later (a wheel held by the plant). What the EPOS4 applies at standstill in QUICK STOP
    ACTIVE is not public: the simulated drive applies nothing after the ramp."""

    def __init__(self, rpm_per_permille_s: float, standstill_rpm: float = 5.0, overrun_s: float = 0.5):
        self.rpm_per_permille_s = rpm_per_permille_s
        self.standstill_rpm = standstill_rpm
        self.overrun_s = overrun_s
        self.reset()

    def reset(self) -> None:
        self.ref_rpm: float | None = None
        self.integral = 0.0
        self.dt_s = 0.01
        self.at_zero_s = 0.0

    def _kp(self) -> float:
        return 0.5 / (max(self.dt_s, 1e-4) * self.rpm_per_permille_s)

    def braking_permille(self, motor_rpm: float) -> float:
        if self.ref_rpm is None:
            return 0.0
        return -self._kp() * (motor_rpm - self.ref_rpm) - self.integral

    def advance(self, dt_s: float, decel_rpm_s: float, motor_rpm: float) -> bool:
        """One step of plant time; True when the ramp has ended."""
        if self.ref_rpm is None:
            self.ref_rpm = motor_rpm
            return False
        self.dt_s = dt_s
        step = max(decel_rpm_s, 1.0) * dt_s
        self.ref_rpm = math.copysign(max(0.0, abs(self.ref_rpm) - step), self.ref_rpm)
        self.integral += self._kp() * (motor_rpm - self.ref_rpm) * dt_s / (10.0 * max(dt_s, 1e-4))
        if self.ref_rpm != 0.0:
            return False
        self.at_zero_s += dt_s
        return abs(motor_rpm) <= self.standstill_rpm or self.at_zero_s >= self.overrun_s


class SimulatedEpos4:
    """One EPOS4 at ``node_id`` driving wheel ``drivetrain`` (1..3). ``driven=False``: motor decoupled.

    The profile it is built from describes the simulated robot: its drivetrain ``direction`` and ``polarity``
    make the mounting (``mount``), so a master with another profile finds a mirrored drivetrain as on a
    real robot.
    """

    def __init__(
        self,
        profile: Profile,
        node_id: int,
        drivetrain: int,
        network: SimNetwork,
        lock: threading.RLock,
        driven: bool = True,
        od: ObjectDictionary | None = None,
    ):
        self.profile = profile
        self.node_id = node_id
        self.drivetrain = drivetrain
        self.driven = driven
        self.network = network
        self.lock = lock
        self.gear = profile.drive.gear_internal.value * profile.drive.gear_shaft.value
        self.od = od if od is not None else build_object_dictionary(profile, node_id)  # od: plant --od FILE
        train = profile.drivetrain_of(node_id)
        polarity = train.polarity.value
        with contextlib.suppress(KeyError):
            self.od[eo.AXIS_CONFIG][4].default = polarity  # the drive as the profile describes it
        # the mounting: the profile describes this robot, so its direction holds under its polarity
        self.mount = train.direction.value * (-1 if polarity else 1)
        self.node = LocalNode(node_id, self.od)
        self.cia = Cia402()
        self.nmt_state = NMT_INITIALISING
        self.mode_display = 0
        self.on_period_change: list[Callable[[float], None]] = []  # called with the period (s) on 0x60C2 writes
        self.on_state_change: Callable[[], None] | None = None  # after RPDOs and SYNC (the plant's epoch)
        self._velocity_rpm = 0
        self._motor_rpm = 0.0  # unrounded, for the drive's own speed control during a quick-stop ramp
        self._ramp = _QuickStopRamp(self._rpm_per_permille_s(profile))
        self.ramps_cut: list[float] = []  # motor rpm at each ramp a controlword ended before its reference hit 0
        self._position_inc = 0
        self._error_code = 0
        self._error_register = 0
        self._history: list[int] = []
        self._sync_rpdo: dict[int, bytes] = {}  # RPDO number -> data waiting for the next SYNC
        self._sync_count = [0, 0, 0, 0]
        self._last_tpdo: dict[int, bytes] = {}
        self._last_tpdo_time = [0.0, 0.0, 0.0, 0.0]
        self._hb_next = 0.0
        self._consumers: dict[int, tuple[int, float]] = {}  # sub -> (producer id, timeout s)
        self._hb_seen: dict[int, float | None] = {}  # producer id -> last heartbeat (monotonic) or None
        self._hb_late: set[int] = set()  # producers overdue at the previous tick
        self._pdo: _PdoConfig | None = None  # decoded 0x1400-0x1A03, rebuilt after any write there
        self._attach()

    # ---------------------------------------------------------------- wiring
    def _attach(self) -> None:
        """Join the network as a LocalNode, but keep NMT and heartbeat in our hands (canopen's are partial)."""
        net = self.network
        net.add_node(self.node)
        net.unsubscribe(COB_NMT, self.node.nmt.on_command)
        net.unsubscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
        self.node._write_callbacks.remove(self.node.nmt.on_write)
        self.node.add_read_callback(self._on_read)
        self.node.add_write_callback(self._on_write)
        net.subscribe(self.node.sdo.rx_cobid, self._on_sdo_request)
        net.subscribe(COB_NMT, self._on_nmt)
        for n in range(4):
            net.subscribe(cobid.COB_RPDO[n] + self.node_id, self._on_rpdo_frame)

    @property
    def silent(self) -> bool:
        return self.network.gate.node_silent(self.node_id)

    def send(self, can_id: int, data: bytes) -> None:
        self.network.send_from(can_id, data, self.node_id)

    # ---------------------------------------------------------------- object dictionary
    def _var(self, index: int, sub: int = 0) -> ODVariable:
        obj = self.od[index]
        return obj if isinstance(obj, ODVariable) else obj[sub]

    def raw(self, index: int, sub: int = 0) -> int:
        """The current value of a stored object (written value, else the default)."""
        var = self._var(index, sub)
        try:
            return var.decode_raw(self.node.data_store[index][sub])
        except KeyError:
            return var.default  # type: ignore[return-value]

    def _store(self, index: int, sub: int, value: int) -> None:
        var = self._var(index, sub)
        self.node.data_store.setdefault(index, {})[sub] = var.encode_raw(value)

    def _on_read(self, index: int, subindex: int, od: ODVariable) -> int | None:
        if index == eo.MOTOR_RATED_TORQUE:
            return self.rated_torque_unm()
        if index == eo.STATUSWORD:
            return self.statusword
        if index == eo.MODES_DISPLAY:
            return self.mode_display
        if index == eo.TORQUE_ACTUAL:
            return self.torque_actual_permille
        if index == eo.POSITION_ACTUAL:
            return self._position_inc
        if index in (eo.VELOCITY_ACTUAL, 0x30D3):
            return self._velocity_rpm
        if index == eo.ERROR_CODE:
            return self._error_code
        if index == eo.ERROR_REGISTER:
            return self._error_register
        if index == eo.ERROR_HISTORY:
            if subindex == 0:
                return len(self._history)
            if subindex > len(self._history):
                raise SdoAbortedError(0x08000024)  # no data available
            return self._history[subindex - 1]
        return None

    def _on_write(self, index: int, subindex: int, od: ODVariable, data: bytes) -> None:
        """Validate and apply a write (SDO or RPDO); raising SdoAbortedError rejects it."""
        value = od.decode_raw(data)
        if od.min is not None and value < od.min:  # the dictionary's limits (canopen only logs them)
            raise SdoAbortedError(ABORT_VALUE_TOO_LOW)
        if od.max is not None and value > od.max:
            raise SdoAbortedError(ABORT_VALUE_TOO_HIGH)
        if eo.RPDO_COMM <= index <= eo.TPDO_MAP + 3:
            self._pdo = None  # stored after this callback returns: decoded again on next use
        if eo.RPDO_COMM <= index <= eo.RPDO_COMM + 3 or eo.TPDO_COMM <= index <= eo.TPDO_COMM + 3:
            self._check_comm_write(index, subindex, value)
            if index <= eo.RPDO_COMM + 3 and subindex == 1:
                self.network.subscribe(value & 0x7FF, self._on_rpdo_frame)  # a master may move an RPDO's COB-ID
        elif eo.RPDO_MAP <= index <= eo.RPDO_MAP + 3 or eo.TPDO_MAP <= index <= eo.TPDO_MAP + 3:
            self._check_map_write(index, subindex, value)
        elif index == eo.CONTROLWORD:
            was_fault, was_ramping = self.cia.state == State.FAULT, self.cia.ramping
            self.cia.controlword(value)
            if was_ramping and not self.cia.ramping and self._ramp.ref_rpm != 0.0:  # ended mid-descent
                self.ramps_cut.append(round(self._motor_rpm, 1))
            if was_fault and self.cia.state != State.FAULT:
                self._error_code = 0
                self._error_register = 0
                self.emcy(EMCY_ERROR_RESET)
        elif index == eo.MODES_OF_OPERATION:
            if value < 1 or not (SUPPORTED_MODES_EPOS4 >> (value - 1)) & 1:
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            self.mode_display = value
        elif index == eo.QUICK_STOP_OPTION:
            if value not in (0, 1, 2, 5, 6):
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            self.cia.quick_stop_option = value
        elif index == eo.ABORT_CONNECTION_OPTION:
            if value not in (0, 1, 2, 3):
                raise SdoAbortedError(ABORT_VALUE_RANGE)
        elif index == eo.PRODUCER_HEARTBEAT:
            self._hb_next = time.monotonic()
        elif index == eo.CONSUMER_HEARTBEAT:
            self._set_consumer(subindex, value)
        elif index == eo.ERROR_HISTORY:
            if value != 0:
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            self._history.clear()
        elif index == eo.INTERPOLATION_PERIOD:
            if subindex == 1 and value == 0:
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            sub_values = {1: self.raw(index, 1), 2: self.raw(index, 2), subindex: value}
            value_, exp = sub_values[1], sub_values[2]
            period_s = value_ / 10 ** (-exp) if exp < 0 else value_ * 10**exp  # 20 / 1000 == 1 / 50 exactly
            for cb in self.on_period_change:
                cb(period_s)

    def _check_comm_write(self, index: int, sub: int, value: int) -> None:
        old = self.raw(index, 1)
        if sub == 1:
            if not (old & PDO_INVALID) and not (value & PDO_INVALID) and (value & 0x7FF) != (old & 0x7FF):
                raise SdoAbortedError(ABORT_VALUE_RANGE)  # change the COB-ID only while the PDO is invalid
            if value & 0x1FFFF800 and not value & 0x20000000:
                raise SdoAbortedError(ABORT_VALUE_RANGE)  # 29-bit IDs are not supported
        elif sub == 2 and 241 <= value <= 253:
            raise SdoAbortedError(ABORT_VALUE_RANGE)

    def _check_map_write(self, index: int, sub: int, value: int) -> None:
        comm = index - eo.RPDO_MAP + eo.RPDO_COMM if index < eo.TPDO_COMM else index - eo.TPDO_MAP + eo.TPDO_COMM
        if not self.raw(comm, 1) & PDO_INVALID:
            raise SdoAbortedError(ABORT_INCOMPATIBLE)  # map only while the PDO is disabled
        is_rpdo = index < eo.TPDO_COMM
        if sub == 0:
            if value > 8:
                raise SdoAbortedError(ABORT_VALUE_TOO_HIGH)
            bits = 0
            for s in range(1, value + 1):
                entry = self.raw(index, s)
                self._check_entry(entry, is_rpdo)
                bits += entry & 0xFF
            if bits > 64:
                raise SdoAbortedError(ABORT_PDO_LENGTH)
            return
        if self.raw(index, 0) != 0:
            raise SdoAbortedError(ABORT_INCOMPATIBLE)  # set sub 0 = 0 before changing entries
        if value:
            self._check_entry(value, is_rpdo)

    def _check_entry(self, entry: int, is_rpdo: bool) -> None:
        index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        if 1 <= index <= 7 and is_rpdo:
            return  # dummy mapping
        try:
            var = self._var(index, sub)
        except KeyError:
            raise SdoAbortedError(ABORT_NOT_MAPPABLE) from None
        if not var.pdo_mappable or len(var) != bits:
            raise SdoAbortedError(ABORT_NOT_MAPPABLE)
        if is_rpdo and var.access_type not in ("rw", "wo"):
            raise SdoAbortedError(ABORT_NOT_MAPPABLE)

    def mapping(self, map_index: int) -> list[tuple[int, int, int]]:
        """The current (index, sub, bits) entries of a PDO mapping record."""
        return [
            ((e >> 16), (e >> 8) & 0xFF, e & 0xFF)
            for e in (self.raw(map_index, s) for s in range(1, self.raw(map_index, 0) + 1))
        ]

    # ---------------------------------------------------------------- values
    @property
    def statusword(self) -> int:
        return self.cia.statusword(self.mode_display)

    def rated_torque_unm(self) -> int:
        """0x6076 as maxon drives hold it: 0x3001:01 mA x 0x3001:05 µNm/A / 1000, in whole µNm."""
        return self.raw(eo.MOTOR_DATA, 1) * self.raw(eo.MOTOR_DATA, 5) // 1000

    def permille_limit(self) -> float:
        """Torque limit in ‰ of 0x6076: ±2000 and the output current limit times the torque constant."""
        rated_unm = self.rated_torque_unm()
        current_limit_unm = self.raw(eo.MOTOR_DATA, 2) * self.raw(eo.MOTOR_DATA, 5) / 1000.0
        return min(float(eo.TORQUE_LIMIT_PERMILLE), 1000.0 * current_limit_unm / rated_unm)

    @property
    def target_torque_permille(self) -> int:
        return int(self.raw(eo.TARGET_TORQUE))

    @property
    def applied_torque_permille(self) -> float:
        """The torque the motor produces in ‰: gated by CiA 402, CST only, saturated, quantised input;
        during a quick-stop ramp the drive's own braking torque instead."""
        if self.cia.ramping:
            limit = self.permille_limit()
            return max(-limit, min(limit, self._ramp.braking_permille(self._motor_rpm)))
        if self.mode_display != eo.MODE_CST or self.cia.torque_gate <= 0.0:
            return 0.0
        cmd = self.target_torque_permille + int(self.raw(0x60B2))
        limit = self.permille_limit()
        return max(-limit, min(limit, float(cmd))) * self.cia.torque_gate

    @property
    def applied_torque_nm(self) -> float:
        """Torque at the wheel shaft, Nm (zero when the motor is decoupled in this setup)."""
        if not self.driven:
            return 0.0
        return (self.wheel_sign() * self.applied_torque_permille / 1000.0 * self.rated_torque_unm()
                * 1e-6 * self.gear)

    def wheel_sign(self) -> int:
        """The drive's frame (command and actual values) → the wheel's: the drivetrain's mounting times the
        polarity 0x3000:04 bit 0 (1 inverts the motor's direction inside the drive)."""
        try:
            inverted = self.raw(eo.AXIS_CONFIG, 4) & 1
        except KeyError:  # a dictionary without the polarity object
            inverted = 0
        return -self.mount if inverted else self.mount

    @property
    def torque_actual_permille(self) -> int:
        return round(self.applied_torque_permille) if self.driven else 0

    def set_wheel(self, omega_rad_s: float, angle_rad: float) -> None:
        """Encoder values from the plant's wheel state: rpm (0x60A9) and increments (0x3000:05) at the motor."""
        motor_rad_s = self.wheel_sign() * omega_rad_s * self.gear
        self._motor_rpm = motor_rad_s * 60.0 / (2.0 * math.pi)
        self._velocity_rpm = round(self._motor_rpm)
        inc = math.floor(self.wheel_sign() * angle_rad * self.gear / (2.0 * math.pi) * self.raw(eo.AXIS_CONFIG, 5))
        self._position_inc = ((inc + 2**31) % 2**32) - 2**31

    # ---------------------------------------------------------------- NMT, boot, reset
    def boot(self) -> None:
        """Power-on: defaults, boot-up message, PRE-OPERATIONAL, CiA 402 in SWITCH ON DISABLED."""
        with self.lock:
            self._reset(application=True)

    def _reset(self, application: bool) -> None:
        store = self.node.data_store
        for index in list(store):
            if application or index < 0x2000:
                del store[index]
        self._pdo = None
        for producer in list(self._hb_seen):
            self.network.unsubscribe(cobid.COB_HEARTBEAT + producer, self._on_heartbeat)
        self._consumers.clear()
        self._hb_seen.clear()
        self._hb_late.clear()
        self._sync_rpdo.clear()
        self._last_tpdo.clear()
        self._sync_count = [0, 0, 0, 0]
        if application:
            self.cia = Cia402()
            self.cia.power_on()
            self._ramp.reset()
            self.mode_display = 0
            self._error_code = 0
            self._error_register = 0
            self._history.clear()
        self.nmt_state = NMT_INITIALISING
        self.send(cobid.COB_HEARTBEAT + self.node_id, b"\x00")  # boot-up
        self.nmt_state = NMT_PRE_OPERATIONAL
        self._hb_next = time.monotonic()

    def _on_nmt(self, can_id: int, data: bytes, timestamp: float) -> None:
        cmd = nmt_command_for(self.node_id, data)
        if cmd is None or self.silent:
            return
        with self.lock:
            if cmd in NMT_COMMAND_STATE:
                self.nmt_state = NMT_COMMAND_STATE[cmd]
            elif cmd in (NMT_RESET_NODE, NMT_RESET_COMMUNICATION):
                self._reset(application=cmd == NMT_RESET_NODE)

    def _on_sdo_request(self, can_id: int, data: bytes, timestamp: float) -> None:
        if self.silent or self.nmt_state == NMT_STOPPED:
            return
        with self.lock:
            self.node.sdo.on_request(can_id, data, timestamp)
        self._after_state_change()

    # ---------------------------------------------------------------- heartbeat
    def _set_consumer(self, sub: int, value: int) -> None:
        producer, timeout_ms = (value >> 16) & 0xFF, value & 0xFFFF
        old = self._consumers.pop(sub, None)
        if old is not None and all(p != old[0] for p, _ in self._consumers.values()):
            self.network.unsubscribe(cobid.COB_HEARTBEAT + old[0], self._on_heartbeat)
            self._hb_seen.pop(old[0], None)
        if producer and timeout_ms:
            self._consumers[sub] = (producer, timeout_ms / 1000.0)
            self._hb_seen.setdefault(producer, None)  # monitoring starts with the first heartbeat
            self.network.subscribe(cobid.COB_HEARTBEAT + producer, self._on_heartbeat)

    def _on_heartbeat(self, can_id: int, data: bytes, timestamp: float) -> None:
        if self.silent:
            return
        with self.lock:
            self._hb_seen[can_id - cobid.COB_HEARTBEAT] = time.monotonic()

    def tick(self, now: float) -> None:
        """Wall-clock duties: heartbeat producer, heartbeat consumer timeout, event-driven TPDOs."""
        with self.lock:
            if self.nmt_state == NMT_INITIALISING:
                return
            period_s = self.raw(eo.PRODUCER_HEARTBEAT) / 1000.0
            if period_s > 0 and now >= self._hb_next:
                self.send(cobid.COB_HEARTBEAT + self.node_id, bytes([self.nmt_state]))
                self._hb_next = max(self._hb_next + period_s, now - period_s)
            for producer, timeout_s in list(self._consumers.values()):
                seen = self._hb_seen.get(producer)
                if seen is None or now - seen <= timeout_s:
                    self._hb_late.discard(producer)
                elif producer not in self._hb_late:
                    # confirmed at the next tick: a plant process that wakes late finds its notifier
                    # thread behind, and a heartbeat not yet read is no lost master (firmware does not
                    # stall); the drive then stops one tick (2 ms by default) after the timeout
                    self._hb_late.add(producer)
                else:
                    self._hb_late.discard(producer)
                    self._hb_seen[producer] = None  # re-armed by the next heartbeat
                    self.communication_lost()
            if self.nmt_state == NMT_OPERATIONAL:
                for tpdo in self._pdo_config().tpdos:
                    if tpdo.trans_type >= 254:
                        self._send_tpdo(tpdo, only_if_changed=True, now=now)

    def communication_lost(self) -> None:
        """Heartbeat consumer timeout: EMCY 0x8130, the action of 0x6007 (3 = quick stop), then the NMT
        reaction of 0x1029:01 (0 = pre-operational, maxon's default: the PDOs stop; 1 none; 2 stopped)."""
        with self.lock:
            self._raise_error(EMCY_HEARTBEAT_LOST, emit=True)
            action = self.raw(eo.ABORT_CONNECTION_OPTION)
            if action == 1:
                self.cia.fault()
            elif action == 2:
                self.cia.disable_voltage()
            elif action == 3:
                self.cia.start_quick_stop()
            try:
                behaviour = self.raw(eo.ERROR_BEHAVIOUR, 1)
            except KeyError:  # a dictionary without 0x1029
                return
            if behaviour == 0 and self.nmt_state == NMT_OPERATIONAL:
                self.nmt_state = NMT_PRE_OPERATIONAL
            elif behaviour == 2:
                self.nmt_state = NMT_STOPPED

    # ---------------------------------------------------------------- errors
    def _raise_error(self, code: int, emit: bool, manufacturer: bytes = b"") -> None:
        self._error_code = code
        self._error_register |= _error_register_bits(code)
        self._history.insert(0, code)
        del self._history[8:]
        if emit:
            self.emcy(code, manufacturer)

    def emcy(self, code: int, manufacturer: bytes = b"") -> None:
        """Send an EMCY frame (8 bytes: code, 0x1001, 5 manufacturer bytes); not in STOPPED."""
        if self.nmt_state in (NMT_PRE_OPERATIONAL, NMT_OPERATIONAL):
            payload = struct.pack("<HB", code, self._error_register) + manufacturer[:5].ljust(5, b"\x00")
            self.send(cobid.COB_EMCY + self.node_id, payload)

    def inject_emcy(self, code: int) -> None:
        """An EMCY as a device would emit for a warning: recorded in 0x1003, no state change."""
        with self.lock:
            self._history.insert(0, code)
            del self._history[8:]
            self.emcy(code)

    def inject_fault(self, code: int) -> None:
        """A drive fault: torque off at once, FAULT, EMCY with ``code``; cleared by a fault reset."""
        with self.lock:
            self.cia.fault()
            self._raise_error(code, emit=True)

    # ---------------------------------------------------------------- PDOs
    def _pdo_config(self) -> _PdoConfig:
        """The PDO communication and mapping objects decoded once (the SYNC path reads them every cycle)."""
        cfg = self._pdo
        if cfg is None:
            rpdo_by_cob: dict[int, int] = {}
            rpdo_sync: list[bool] = []
            rpdo_maps: list[tuple[tuple[int, int, int], ...]] = []
            for n in range(4):
                cob = self.raw(eo.RPDO_COMM + n, 1)
                if not cob & PDO_INVALID:
                    rpdo_by_cob.setdefault(cob & 0x7FF, n)
                rpdo_sync.append(self.raw(eo.RPDO_COMM + n, 2) <= 240)
                rpdo_maps.append(tuple(self.mapping(eo.RPDO_MAP + n)))
            tpdos = tuple(
                _Tpdo(n, self.raw(eo.TPDO_COMM + n, 1), int(self.raw(eo.TPDO_COMM + n, 2)),
                      self.raw(eo.TPDO_COMM + n, 3) * 100e-6, entries, *self._tpdo_codec(entries))
                for n, entries in ((n, tuple(self.mapping(eo.TPDO_MAP + n))) for n in range(4))
            )
            cfg = self._pdo = _PdoConfig(rpdo_by_cob, tuple(rpdo_sync), tuple(rpdo_maps), tpdos)
        return cfg

    def _on_rpdo_frame(self, can_id: int, data: bytes, timestamp: float) -> None:
        if self.silent:
            return
        with self.lock:
            if self.nmt_state != NMT_OPERATIONAL:
                return
            cfg = self._pdo_config()
            n = cfg.rpdo_by_cob.get(can_id)
            if n is None:
                return
            if cfg.rpdo_sync[n]:
                self._sync_rpdo[n] = bytes(data)
            else:
                self._apply_rpdo(n, bytes(data))
        self._after_state_change()

    def _apply_rpdo(self, n: int, data: bytes) -> None:
        entries = self._pdo_config().rpdo_maps[n]
        if sum(bits for _, _, bits in entries) > 8 * len(data):
            self.emcy(EMCY_PDO_LENGTH)
            return
        offset = 0
        # target values first, controlword last, as a drive latches the whole frame then acts on it
        writes: list[tuple[int, int, bytes]] = []
        for index, sub, bits in entries:
            size = bits // 8
            chunk = data[offset : offset + size]
            offset += size
            if not 1 <= index <= 7:
                writes.append((index, sub, chunk))
        writes.sort(key=lambda w: w[0] == eo.CONTROLWORD)
        for index, sub, chunk in writes:
            with contextlib.suppress(SdoAbortedError):  # an invalid value in a PDO: the last valid one stays
                self.node.set_data(index, sub, chunk)

    def _tpdo_codec(
        self, entries: tuple[tuple[int, int, int], ...]
    ) -> tuple[struct.Struct | None, tuple[Callable[[], int], ...]]:
        """One little-endian struct for a TPDO's mapped objects and a getter per object, or (None, ())."""
        codes, getters = ["<"], []
        for index, sub, bits in entries:
            try:
                var = self._var(index, sub)
            except KeyError:
                return None, ()
            st = var.STRUCT_TYPES.get(var.data_type)
            if st is None or var.data_type not in INTEGER_TYPES or 8 * st.size != bits:
                return None, ()
            codes.append(st.format.lstrip("<>=!@"))
            getters.append(functools.partial(self._read_value, index, sub, var))
        return struct.Struct("".join(codes)), tuple(getters)

    def _read_value(self, index: int, sub: int, var: ODVariable) -> int:
        """What an SDO upload of index:sub returns, as a number (LocalNode.get_data's order)."""
        value = self._on_read(index, sub, var)
        if value is not None:
            return int(value)
        stored = self.node.data_store.get(index, {}).get(sub)
        if stored is not None:
            return var.decode_raw(stored)  # type: ignore[return-value]
        return var.value if var.value is not None else var.default  # type: ignore[return-value]

    def _tpdo_data(self, tpdo: _Tpdo) -> bytes:
        if tpdo.codec is not None:
            return tpdo.codec.pack(*[get() for get in tpdo.getters])
        out = bytearray()
        for index, sub, bits in tpdo.entries:
            out += self.node.get_data(index, sub)[: bits // 8]
        return bytes(out)

    def _send_tpdo(self, tpdo: _Tpdo, only_if_changed: bool, now: float | None = None) -> None:
        if tpdo.cob & PDO_INVALID:
            return
        n = tpdo.number
        data = self._tpdo_data(tpdo)
        if only_if_changed and self._last_tpdo.get(n) == data:
            return
        if now is not None:
            if now - self._last_tpdo_time[n] < tpdo.inhibit_s:
                return
            self._last_tpdo_time[n] = now
        self._last_tpdo[n] = data
        self.send(tpdo.cob & 0x7FF, data)

    def on_sync(self) -> None:
        """SYNC: latch synchronous RPDOs, then send TPDOs due by transmission type (0, 1..240)."""
        if self.silent:
            return
        with self.lock:
            if self.nmt_state != NMT_OPERATIONAL:
                return
            for n in sorted(self._sync_rpdo):
                self._apply_rpdo(n, self._sync_rpdo.pop(n))
            for tpdo in self._pdo_config().tpdos:
                tt = tpdo.trans_type
                if tt == 0:
                    self._send_tpdo(tpdo, only_if_changed=True)
                elif tt <= 240:
                    self._sync_count[tpdo.number] += 1
                    if self._sync_count[tpdo.number] >= tt:
                        self._sync_count[tpdo.number] = 0
                        self._send_tpdo(tpdo, only_if_changed=False)
        self._after_state_change()

    def _after_state_change(self) -> None:
        if self.on_state_change is not None:
            self.on_state_change()

    def advance(self, dt_s: float) -> None:
        """Plant time passes: progress the quick-stop ramp (0x6085, or 0x6084 for 0x605A = 1, 5)."""
        with self.lock:
            if not self.cia.ramping:
                self._ramp.reset()
                return
            option = self.cia.quick_stop_option
            decel = self.raw(eo.PROFILE_DECELERATION if option in (1, 5) else eo.QUICK_STOP_DECELERATION)
            if self._ramp.advance(dt_s, float(decel), self._motor_rpm):
                self.cia.end_ramp()

    def _rpm_per_permille_s(self, profile: Profile) -> float:
        """Motor rpm/s that 1 ‰ gives a free wheel (J_w only): the scale of the drive's brake gain."""
        wheel_nm = self.raw(eo.MOTOR_RATED_TORQUE) * 1e-9 * self.gear
        return wheel_nm / profile.crawler.wheel_inertia_kgm2.value * self.gear * 60.0 / (2.0 * math.pi)

    def status(self) -> DriveStatus:
        with self.lock:
            return DriveStatus(
                node_id=self.node_id,
                drivetrain=self.drivetrain,
                nmt_state=NMT_STATE_NAMES.get(self.nmt_state, str(self.nmt_state)),
                state=self.cia.state,
                statusword=self.statusword,
                mode_display=self.mode_display,
                target_torque_permille=self.target_torque_permille,
                applied_torque_permille=self.applied_torque_permille,
                applied_torque_nm=self.applied_torque_nm,
                error_code=self._error_code,
                silent=self.silent,
                ramps_cut=tuple(self.ramps_cut),
            )
