"""The master's driver for one maxon EPOS4 in cyclic synchronous torque (CST) mode.

Two phases. Set-up (SDO, may block): ``identify`` → ``check_identity`` → ``configure`` (pre-operational:
heartbeat 0x1017, consumer 0x1016 on the master's heartbeat, 0x60C2:01, 0x6060 = 10, PDO mapping) →
``start``. Cycle path (no SDO, no logging, a few struct calls): ``write_torque`` stores the command,
``send_rpdo`` steps the CiA 402 machine and sends RPDO1; TPDO1/TPDO2 arrive on the notifier thread and
are stored as one tuple each, with the reception time. The caller sends SYNC (see ``bench.Bench``).
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import canopen
from canopen.sdo.exceptions import SdoAbortedError, SdoError

from ..config.profile import Profile
from ..errors import BusError
from ..protocol import cobid, nmt, pdo
from ..protocol import objects as od
from .cia402 import SW_TARGET_FOLLOWED, Cia402Machine, Goal, State
from .units import DriveScaling

_RPDO1, _TPDO1, _TPDO2 = pdo.RPDO1_STRUCT, pdo.TPDO1_STRUCT, pdo.TPDO2_STRUCT
_U8, _I8, _U16, _I16, _U32 = (struct.Struct(f) for f in ("<B", "<b", "<H", "<h", "<I"))


class DriveError(BusError):
    """A drive that cannot be set up (SDO timeout or abort); the message names node, object and cause."""


class DriveMismatchError(DriveError):
    """A drive whose identity or scaling differs from the profile: it is never enabled."""


@dataclass(frozen=True)
class DriveIdentityReport:
    """What a drive reported over SDO at start-up (revision: 0x1018:03)."""

    node_id: int
    device_type: int
    vendor_id: int
    product_code: int
    revision: int
    motor_rated_torque_unm: int
    nominal_current_ma: int
    torque_constant_unm_per_a: int
    velocity_unit: int
    encoder_increments_per_rev: int


_IDENTITY_OBJECTS = (  # field, index, sub, struct, description
    ("device_type", od.DEVICE_TYPE, 0, _U32, "device type"),
    ("vendor_id", od.IDENTITY, 1, _U32, "vendor ID"),
    ("product_code", od.IDENTITY, 2, _U32, "product code"),
    ("revision", od.IDENTITY, 3, _U32, "revision"),
    ("motor_rated_torque_unm", od.MOTOR_RATED_TORQUE, 0, _U32, "motor rated torque µNm"),
    ("nominal_current_ma", od.MOTOR_DATA, 1, _U32, "nominal current mA"),
    ("torque_constant_unm_per_a", od.MOTOR_DATA, 5, _U32, "torque constant µNm/A"),
    ("velocity_unit", od.SI_UNIT_VELOCITY, 0, _U32, "SI unit velocity"),
    ("encoder_increments_per_rev", od.AXIS_CONFIG, 5, _U32, "encoder increments per revolution"),
)
_HEX_FIELDS = {"device_type", "vendor_id", "product_code", "revision", "velocity_unit"}


def identity_problems(report: DriveIdentityReport, profile: Profile) -> list[str]:
    """One line per object that differs from the profile's ``can.drive`` (revision null = any)."""
    expected = profile.can.drive
    problems: list[str] = []
    for name, index, sub, _fmt, text in _IDENTITY_OBJECTS:
        want = getattr(expected, name).value
        if want is None:
            continue
        found = getattr(report, name)
        if round(float(want)) != found:
            fmt = (lambda v: f"0x{int(v):08X}") if name in _HEX_FIELDS else (lambda v: f"{v:g}")
            problems.append(
                f"node {report.node_id}: 0x{index:04X}:{sub:02X} {text}: expected {fmt(want)} "
                f"(profile can.drive.{name}), found {fmt(found)}"
            )
    return problems


@dataclass(frozen=True)
class TpdoSample:
    """Latest cyclic values of one drive; ``*_s`` are monotonic reception times (None = never)."""

    statusword: int | None
    mode_display: int | None
    torque_permille: int
    position_inc: int
    velocity_rpm: int
    tpdo1_s: float | None
    tpdo2_s: float | None


class Epos4Drive:
    """One EPOS4 on the network: SDO set-up, then RPDO out / TPDO in once per cycle."""

    def __init__(
        self,
        network: canopen.Network,
        node_id: int,
        profile: Profile,
        setup: str,
        *,
        driven: bool = True,
        transition_timeout_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.network = network
        self.node_id = node_id
        self.profile = profile
        self.driven = driven
        self._clock = clock
        can_cfg = profile.can
        self.stale_cycles = can_cfg.stale_cycles.value
        self.node = canopen.RemoteNode(node_id, canopen.ObjectDictionary())
        self.node.sdo.RESPONSE_TIMEOUT = can_cfg.sdo_timeout_s.value
        network.add_node(self.node)
        # Only canopen's SDO client is used. Its NMT and EMCY consumers parse every heartbeat / EMCY
        # unchecked: a corrupted heartbeat byte leaves an unknown NMT state that makes canopen's own
        # send_command raise KeyError (seen inside the safe stop), a short EMCY raises struct.error. The
        # bench's watchers parse those frames defensively instead (devices/watchers.py).
        for cob, cb in self._canopen_consumers():
            network.unsubscribe(cob, cb)
        self.scaling = DriveScaling.from_profile(profile, setup, node_id=node_id)
        self.expected_polarity = profile.drivetrain_of(node_id).polarity.value
        self.polarity: int | None = None  # 0x3000:04 bit 0 as read (None: the drive has no such object)
        self.machine = Cia402Machine(node_id, transition_timeout_s)
        self.identity: DriveIdentityReport | None = None
        self.rpdo_cob = cobid.COB_RPDO[0] + node_id
        self.command_permille = 0
        self.streaming = False  # set once operation enabled and mode display 10 were confirmed
        self.bit12_drops = 0  # times statusword bit 12 went clear while streaming (counted in the record)
        self.bit12_clear_cycles = 0  # consecutive cycles with bit 12 clear while streaming
        self._t1: tuple[int, int, int, float] | None = None
        self._t2: tuple[int, int, float] | None = None
        self._rx1_count = 0
        self.rx_event = threading.Event()  # set on every TPDO: lock-step waits without polling
        self._rx2_count = 0
        self._seen_rx1 = 0
        self.missed_cycles = 0
        self._stop_mark: tuple[int, int, float] | None = None  # (TPDO1, TPDO2 counts, time) at quick stop
        self.stop_ramp_s: float | None = None  # how long the drive's own quick-stop ramp took
        self.malformed = {"TPDO1": 0, "TPDO2": 0}  # frames with a DLC other than the PDO plan's: ignored
        network.subscribe(cobid.COB_TPDO[0] + node_id, self._on_tpdo1)
        network.subscribe(cobid.COB_TPDO[1] + node_id, self._on_tpdo2)

    # ---- set-up (SDO) -------------------------------------------------------------------------
    def _upload(self, index: int, sub: int, fmt: struct.Struct, text: str) -> int:
        try:
            data = self.node.sdo.upload(index, sub)
        except SdoError as exc:
            raise DriveError(f"node {self.node_id}: SDO read 0x{index:04X}:{sub:02X} ({text}) failed: {exc}") from None
        if len(data) < fmt.size:
            data = data + bytes(fmt.size - len(data))
        return fmt.unpack_from(data, 0)[0]

    def _download(self, index: int, sub: int, fmt: struct.Struct, value: int, text: str) -> None:
        try:
            self.node.sdo.download(index, sub, fmt.pack(value))
        except SdoError as exc:
            raise DriveError(
                f"node {self.node_id}: SDO write 0x{index:04X}:{sub:02X} ({text}) = {value} failed: {exc}"
            ) from None

    def identify(self) -> DriveIdentityReport:
        """Read identity and scaling objects; raises DriveError when the drive does not answer."""
        values = {name: self._upload(index, sub, fmt, text) for name, index, sub, fmt, text in _IDENTITY_OBJECTS}
        self.identity = DriveIdentityReport(node_id=self.node_id, **values)
        return self.identity

    def check_identity(self) -> None:
        """Refuse (DriveMismatchError) a drive whose identity/scaling disagrees with the profile."""
        report = self.identity or self.identify()
        problems = identity_problems(report, self.profile)
        if problems:
            raise DriveMismatchError("; ".join(problems) + " (refusing to enable this drive)")
        polarity = self.read_polarity()
        if polarity is not None and polarity != self.expected_polarity:
            dt = self.profile.drivetrain_of(self.node_id)
            raise DriveMismatchError(
                f"node {self.node_id}: 0x3000:04 polarity (bit 0): expected {self.expected_polarity} (profile "
                f"drivetrains[{dt.drivetrain}].polarity, the setting direction {dt.direction.value:+d} holds for), "
                f"found {polarity} (refusing to enable this drive; `crawlerbench jog` measures the direction)")
        self.scaling = DriveScaling(
            gear_ratio=self.scaling.gear_ratio, rated_torque_unm=report.motor_rated_torque_unm,
            increments_per_rev=report.encoder_increments_per_rev, limit_nm=self.scaling.limit_nm,
            direction=self.scaling.direction,
        )

    def read_polarity(self) -> int | None:
        """0x3000:04 bit 0 (1 = motor direction inverted in the drive), None where the drive has no such
        object (the SDO is aborted); raises DriveError when the drive does not answer."""
        try:
            data = self.node.sdo.upload(od.AXIS_CONFIG, 4)
        except SdoAbortedError:
            self.polarity = None
            return None
        except SdoError as exc:
            raise DriveError(f"node {self.node_id}: SDO read 0x3000:04 (polarity) failed: {exc}") from None
        self.polarity = (data[0] & 1) if data else 0
        return self.polarity

    def _map_pdo(self, comm: int, mapping: int, cob_id: int, entries: tuple[pdo.MappedObject, ...] | None) -> None:
        self._download(comm, 1, _U32, cob_id | 0x80000000, "PDO COB-ID, disabled")
        if entries is None:
            return
        self._download(mapping, 0, _U8, 0, "PDO mapping count")
        for i, entry in enumerate(entries, start=1):
            self._download(mapping, i, _U32, entry.mapping_entry, "PDO mapping entry")
        self._download(mapping, 0, _U8, len(entries), "PDO mapping count")
        self._download(comm, 2, _U8, pdo.TRANSMISSION_SYNC_EVERY, "PDO transmission type")
        self._download(comm, 1, _U32, cob_id, "PDO COB-ID, enabled")

    def configure(self, cycle_ms: int, heartbeat_scale: float = 1.0) -> None:
        """Pre-operational set-up: heartbeats, cycle time, CST, the PDO plan; other PDOs disabled."""
        can_cfg = self.profile.can
        self._nmt(nmt.NMT_ENTER_PRE_OPERATIONAL)
        self._download(od.PRODUCER_HEARTBEAT, 0, _U16, round(can_cfg.drive_heartbeat_ms.value), "heartbeat producer")
        timeout_ms = min(0xFFFF, round(can_cfg.drive_consumer_timeout_ms.value * heartbeat_scale))
        consumer = (can_cfg.master_node_id.value << 16) | timeout_ms
        self._download(od.CONSUMER_HEARTBEAT, 1, _U32, consumer, "heartbeat consumer (master)")
        self._download(od.ABORT_CONNECTION_OPTION, 0, _I16, can_cfg.drive.comm_loss_action.value,
                       "abort connection option")
        self._download(od.INTERPOLATION_PERIOD, 1, _U8, cycle_ms, "interpolation period ms")
        self._download(od.MODES_OF_OPERATION, 0, _I8, od.MODE_CST, "modes of operation")
        n = self.node_id
        self._map_pdo(od.RPDO_COMM, od.RPDO_MAP, cobid.COB_RPDO[0] + n, pdo.RPDO1)
        for k in (1, 2, 3):
            self._map_pdo(od.RPDO_COMM + k, od.RPDO_MAP + k, cobid.COB_RPDO[k] + n, None)
        self._map_pdo(od.TPDO_COMM, od.TPDO_MAP, cobid.COB_TPDO[0] + n, pdo.TPDO1)
        self._map_pdo(od.TPDO_COMM + 1, od.TPDO_MAP + 1, cobid.COB_TPDO[1] + n, pdo.TPDO2)
        for k in (2, 3):
            self._map_pdo(od.TPDO_COMM + k, od.TPDO_MAP + k, cobid.COB_TPDO[k] + n, None)

    def _nmt(self, command: int) -> None:
        """One NMT frame to this node, built here: nothing a received frame said can make it fail."""
        self.network.send_message(cobid.COB_NMT, bytes([command, self.node_id]))

    def start(self) -> None:
        """NMT start: PDOs flow from the next SYNC on."""
        self._nmt(nmt.NMT_START)

    def enter_pre_operational(self) -> None:
        self._nmt(nmt.NMT_ENTER_PRE_OPERATIONAL)

    def release_master_watch(self, timeout_s: float = 0.1) -> bool:
        """After a stop: 0x1016:01 = 0, so the silent master does not leave a heartbeat fault behind.

        Best effort (short timeout, no retry); False when the drive did not confirm.
        """
        saved = (self.node.sdo.RESPONSE_TIMEOUT, self.node.sdo.MAX_RETRIES)
        # canopen counts attempts: MAX_RETRIES = 0 would retry forever on a silent node
        self.node.sdo.RESPONSE_TIMEOUT, self.node.sdo.MAX_RETRIES = timeout_s, 1
        try:
            self.node.sdo.download(od.CONSUMER_HEARTBEAT, 1, _U32.pack(0))
            return True
        except SdoError:
            return False
        finally:
            self.node.sdo.RESPONSE_TIMEOUT, self.node.sdo.MAX_RETRIES = saved

    # ---- notifier thread ----------------------------------------------------------------------
    def _on_tpdo1(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) != _TPDO1.size:  # not the mapped length: counted, never decoded (CiA 301 0x8210)
            self.malformed["TPDO1"] += 1
            return
        sw, mode, torque = _TPDO1.unpack_from(data, 0)
        self._t1 = (sw, mode, torque, self._clock())
        self._rx1_count += 1
        self.rx_event.set()

    def _on_tpdo2(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) != _TPDO2.size:
            self.malformed["TPDO2"] += 1
            return
        pos, vel = _TPDO2.unpack_from(data, 0)
        self._t2 = (pos, vel, self._clock())
        self._rx2_count += 1
        self.rx_event.set()

    # ---- cycle path ---------------------------------------------------------------------------
    @property
    def tpdo1_count(self) -> int:
        """TPDO1 frames received so far (grows by one per answered SYNC)."""
        return self._rx1_count

    @property
    def tpdo2_count(self) -> int:
        """TPDO2 frames (position, velocity) received so far."""
        return self._rx2_count

    @property
    def statusword(self) -> int | None:
        t1 = self._t1
        return None if t1 is None else t1[0]

    @property
    def ready_for_torque(self) -> bool:
        """Operation enabled and mode display = CST. Statusword bit 12 ("drive follows the command value")
        is not required: its CST meaning on the EPOS4 is not confirmed; ``send_rpdo`` counts its drops."""
        t1 = self._t1
        return t1 is not None and self.machine.state is State.OPERATION_ENABLED and t1[1] == od.MODE_CST

    def not_ready_reason(self) -> str:
        t1 = self._t1
        if t1 is None:
            return f"node {self.node_id}: no TPDO1 (statusword) received"
        parts = [f"state '{self.machine.state.value}' (statusword 0x{t1[0]:04X})"]
        if t1[1] != od.MODE_CST:
            parts.append(f"mode display {t1[1]}, expected {od.MODE_CST} (CST)")
        return f"node {self.node_id}: " + ", ".join(parts)

    def write_torque(self, torque_nm: float) -> int:
        """Store the wheel torque for the next RPDO; returns the ‰ that will be sent."""
        self.command_permille = self.scaling.torque_nm_to_permille(torque_nm) if self.driven else 0
        return self.command_permille

    def send_rpdo(self, now_s: float) -> int:
        """Step the state machine and send RPDO1; torque only while streaming. May raise Cia402Timeout."""
        cw = self.machine.step(self.statusword, now_s)
        if self.machine.goal is Goal.ENABLED and self.ready_for_torque:
            self.streaming = True
        torque = self.command_permille if (self.streaming and self.ready_for_torque) else 0
        if self.streaming and self._t1 is not None and not self._t1[0] & SW_TARGET_FOLLOWED:
            self.bit12_drops += self.bit12_clear_cycles == 0
            self.bit12_clear_cycles += 1
        else:
            self.bit12_clear_cycles = 0
        self.network.send_message(self.rpdo_cob, _RPDO1.pack(cw, torque, od.MODE_CST))
        return torque

    # ---- the stop -----------------------------------------------------------------------------
    def begin_stop(self, now_s: float) -> None:
        """First step of the stop: quick stop where the drive may hold torque, disable voltage otherwise."""
        self.command_permille = 0
        self.streaming = False
        self.stop_ramp_s = None
        if self.machine.state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
            self._stop_mark = (self._rx1_count, self._rx2_count, now_s)
            self.machine.set_goal(Goal.QUICK_STOP, now_s)
        else:
            self._stop_mark = None
            self.machine.set_goal(Goal.DISABLED, now_s)

    @property
    def quick_stopping(self) -> bool:
        """True when ``begin_stop`` sent this drive into its quick-stop ramp."""
        return self._stop_mark is not None

    def stop_settled(self, standstill_rpm: float, now_s: float) -> bool:
        """Disable voltage may follow: the quick-stop ramp has ended (QUICK STOP ACTIVE and a speed from
        after the quick stop below ``standstill_rpm``, or the drive left on its own to switch on disabled /
        fault); a drive not quick-stopped once its goal is reached. A drive silent since the stop began
        for longer than the transition timeout is not waited for (disable voltage goes out anyway)."""
        mark = self._stop_mark
        if mark is None:
            return self.machine.reached
        rx1, rx2, t0 = mark
        if self._rx1_count == rx1:
            return now_s - t0 > self.machine.transition_timeout_s
        if not self.machine.reached:
            return False
        if self.machine.state is State.QUICK_STOP_ACTIVE:
            t2 = self._t2
            if self._rx2_count == rx2 or t2 is None or abs(t2[1]) > standstill_rpm:
                return False
        if self.stop_ramp_s is None:
            self.stop_ramp_s = now_s - t0
        return True

    def update_staleness(self) -> bool:
        """Once per cycle: True when no TPDO1 arrived for more than ``stale_cycles`` cycles."""
        count = self._rx1_count
        if count != self._seen_rx1:
            self._seen_rx1 = count
            self.missed_cycles = 0
        else:
            self.missed_cycles += 1
        return self.missed_cycles > self.stale_cycles

    @property
    def stale(self) -> bool:
        return self.missed_cycles > self.stale_cycles

    def sample(self) -> TpdoSample:
        t1, t2 = self._t1, self._t2
        return TpdoSample(
            statusword=None if t1 is None else t1[0], mode_display=None if t1 is None else t1[1],
            torque_permille=0 if t1 is None else t1[2], position_inc=0 if t2 is None else t2[0],
            velocity_rpm=0 if t2 is None else t2[1], tpdo1_s=None if t1 is None else t1[3],
            tpdo2_s=None if t2 is None else t2[2],
        )

    def _canopen_consumers(self) -> tuple[tuple[int, Callable], ...]:
        """canopen's own heartbeat, EMCY and NMT-command callbacks for this node (unused here)."""
        return ((cobid.COB_HEARTBEAT + self.node_id, self.node.nmt.on_heartbeat),
                (cobid.COB_EMCY + self.node_id, self.node.emcy.on_emcy), (cobid.COB_NMT, self.node.nmt.on_command))

    def close(self) -> None:
        for cob, cb in ((cobid.COB_TPDO[0], self._on_tpdo1), (cobid.COB_TPDO[1], self._on_tpdo2)):
            if cob + self.node_id in self.network.subscribers:
                self.network.unsubscribe(cob + self.node_id, cb)
        if self.network.nodes.get(self.node_id) is self.node:
            for cob, cb in self._canopen_consumers():  # re-subscribed so canopen's removal finds them
                self.network.subscribe(cob, cb)
            del self.network[self.node_id]


