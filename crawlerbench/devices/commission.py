"""Commissioning: read from each drive what the profile states about it, check the drives agree, and
say what a profile written from them would hold.

Read only, by SDO, before anything is configured or enabled: identity (0x1000, 0x1018:01..04), the
scaling the bench converts with (0x6076, 0x3001:01/05, 0x3000:05, 0x60A9), and what bounds the motor
(0x3001:02 output current limit, 0x6072 max torque where present, 0x6080 max motor speed, 0x605A
quick-stop option, 0x3000:04 polarity). The three drivetrains share one ``can.drive`` section, so
every object it holds must read the same on every drive; a drive that differs is named, with its
drivetrain. 0x6007 is shown but never taken from the drive: the bench writes the profile's value at
bring-up (a drive's own setting must not switch off its reaction to a lost master).
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import canopen
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

from ..bus.pacing import retry_on_full_queue
from ..config.profile import MOTOR_DATA_TOLERANCE_UNM, Profile
from ..protocol import objects as od

ABORT_NO_OBJECT = 0x06020000
ABORT_NO_SUBINDEX = 0x06090011
_U16, _I16, _U32 = (struct.Struct(f) for f in ("<H", "<h", "<I"))


@dataclass(frozen=True)
class Read:
    """One object commissioning reads. ``field``: the ``can.drive`` field that states it (None: shown only).

    ``agree``: every drive must report the same value; ``required``: a drive without it is refused;
    ``take``: a profile written from the drives takes the drive's value; ``compare``: a difference
    between drives is worth a note (not for serial numbers)."""

    key: str
    index: int
    sub: int
    fmt: struct.Struct
    text: str
    field: str | None = None
    agree: bool = False
    required: bool = False
    take: bool = True
    hex: bool = False
    compare: bool = True


READS: tuple[Read, ...] = (
    Read("device_type", od.DEVICE_TYPE, 0, _U32, "device type", "device_type", True, True, hex=True),
    Read("vendor_id", od.IDENTITY, 1, _U32, "vendor ID", "vendor_id", True, True, hex=True),
    Read("product_code", od.IDENTITY, 2, _U32, "product code", "product_code", True, True, hex=True),
    Read("revision", od.IDENTITY, 3, _U32, "revision (firmware)", "revision", False, True, hex=True),
    Read("serial", od.IDENTITY, 4, _U32, "serial number", hex=True, compare=False),
    Read("motor_rated_torque_unm", od.MOTOR_RATED_TORQUE, 0, _U32, "motor rated torque µNm",
         "motor_rated_torque_unm", True, True),
    Read("nominal_current_ma", od.MOTOR_DATA, 1, _U32, "nominal current mA", "nominal_current_ma", True, True),
    Read("output_current_limit_ma", od.MOTOR_DATA, 2, _U32, "output current limit mA"),
    Read("torque_constant_unm_per_a", od.MOTOR_DATA, 5, _U32, "torque constant µNm/A",
         "torque_constant_unm_per_a", True, True),
    Read("encoder_increments_per_rev", od.AXIS_CONFIG, od.AXIS_CONFIG_RESOLUTION, _U32,
         "main sensor resolution inc/rev", "encoder_increments_per_rev", True, True),
    Read("axis_config_misc", od.AXIS_CONFIG, od.AXIS_CONFIG_MISC, _U32, "axis config misc (bit 0 polarity)",
         hex=True),
    Read("velocity_unit", od.SI_UNIT_VELOCITY, 0, _U32, "SI unit velocity", "velocity_unit", True, True, hex=True),
    Read("max_torque_permille", od.MAX_TORQUE, 0, _U16, "max torque ‰"),
    Read("max_motor_speed_rpm", od.MAX_MOTOR_SPEED, 0, _U32, "max motor speed rpm"),
    Read("quick_stop_option", od.QUICK_STOP_OPTION, 0, _I16, "quick stop option code"),
    Read("comm_loss_action", od.ABORT_CONNECTION_OPTION, 0, _I16, "abort connection option (set by the bench)",
         "comm_loss_action", take=False),
)
READ_BY_KEY = {r.key: r for r in READS}


def fmt_value(read: Read, value: object) -> str:
    if value is None:
        return "-"
    if read.hex and isinstance(value, int):
        return f"0x{value:08X}"
    return f"{value:g}" if isinstance(value, float) else str(value)


def where(read: Read) -> str:
    return f"0x{read.index:04X}:{read.sub:02X}"


@dataclass
class DriveReading:
    """What one drive answered: ``values`` by key (None = absent), ``error`` when it stopped answering."""

    node_id: int
    drivetrain: int
    values: dict[str, int | None] = field(default_factory=dict)
    absent: dict[str, str] = field(default_factory=dict)  # key -> abort text
    error: str | None = None

    @property
    def answered(self) -> bool:
        return self.error is None


def _upload(node: canopen.RemoteNode, read: Read) -> int:
    data, _ = retry_on_full_queue(lambda: node.sdo.upload(read.index, read.sub),
                                  f"node {node.id}: SDO {where(read)}")
    if len(data) < read.fmt.size:
        data = bytes(data) + bytes(read.fmt.size - len(data))
    return read.fmt.unpack_from(data, 0)[0]


def read_drive(network: canopen.Network, node_id: int, drivetrain: int, timeout_s: float) -> DriveReading:
    """Every object of READS from one drive; stops at the first SDO timeout (the node is missing)."""
    node = canopen.RemoteNode(node_id, canopen.ObjectDictionary())
    node.sdo.RESPONSE_TIMEOUT = timeout_s
    network.add_node(node)
    reading = DriveReading(node_id, drivetrain)
    try:
        for read in READS:
            try:
                reading.values[read.key] = _upload(node, read)
            except SdoAbortedError as exc:
                reading.values[read.key] = None
                reading.absent[read.key] = f"SDO abort 0x{exc.code:08X}" + (
                    " (object does not exist)" if exc.code in (ABORT_NO_OBJECT, ABORT_NO_SUBINDEX) else "")
            except SdoCommunicationError as exc:
                reading.error = f"node {node_id} (drivetrain {drivetrain}): no answer to SDO {where(read)} " \
                                f"({read.text}) within {timeout_s:g} s: {exc}"
                break
    finally:
        del network[node_id]  # unsubscribes the node's SDO client
    return reading


@dataclass
class Commissioning:
    """The drives' answers and the verdict: ``missing`` (exit 3), ``problems`` (exit 1), ``updates``."""

    readings: list[DriveReading]
    missing: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    agreed: dict[str, int | None] = field(default_factory=dict)  # key -> the value all drives share
    changes: list[str] = field(default_factory=list)  # can.drive fields whose drive value differs

    @property
    def ok(self) -> bool:
        return not self.missing and not self.problems


def _nodes(readings: list[DriveReading], pred: Callable[[DriveReading], bool]) -> str:
    hits = [r for r in readings if pred(r)]
    if len(hits) == 1:
        return f"node {hits[0].node_id} (drivetrain {hits[0].drivetrain})"
    return "nodes " + ", ".join(str(r.node_id) for r in hits)


def _agreement(result: Commissioning, read: Read) -> None:
    """The value every answering drive shares, or one problem naming the drives that differ."""
    readings = [r for r in result.readings if r.answered]
    counts = Counter(r.values.get(read.key) for r in readings)
    if len(counts) == 1:
        result.agreed[read.key] = next(iter(counts))
        return
    majority, n = counts.most_common(1)[0]
    if n * 2 <= len(readings):  # no majority: list everyone
        parts = [f"{_nodes(readings, lambda r, v=v: r.values.get(read.key) == v)} {fmt_value(read, v)}"
                 for v in counts]
        text = ", ".join(parts)
    else:
        odd = [v for v in counts if v != majority]
        parts = [f"{_nodes(readings, lambda r, v=v: r.values.get(read.key) == v)} reports {fmt_value(read, v)}"
                 for v in odd]
        text = "; ".join(parts) + f", the others {fmt_value(read, majority)}"
    if read.required:
        result.problems.append(f"drives disagree on {where(read)} {read.text}: {text}")
    else:
        result.notes.append(f"drives differ on {where(read)} {read.text}: {text}")


def _check_drive(result: Commissioning, r: DriveReading) -> None:
    """Per drive: an EPOS4, every required object present, motor data as a maxon drive holds them."""
    who = f"node {r.node_id} (drivetrain {r.drivetrain})"
    for key, why in r.absent.items():
        read = READ_BY_KEY[key]
        if read.required:
            result.problems.append(f"{who}: {where(read)} {read.text}: {why}")
    v = r.values
    if v.get("device_type") not in (None, od.DEVICE_TYPE_CIA402_SERVO) or v.get("vendor_id") not in (
            None, od.VENDOR_MAXON):
        result.problems.append(f"{who}: not a maxon CiA 402 drive (0x1000 = {fmt_value(READS[0], v.get('device_type'))}"
                               f", vendor {fmt_value(READS[1], v.get('vendor_id'))})")
    rated, current, kt = (v.get(k) for k in ("motor_rated_torque_unm", "nominal_current_ma",
                                              "torque_constant_unm_per_a"))
    if None not in (rated, current, kt) and abs(rated - current * kt / 1000.0) >= MOTOR_DATA_TOLERANCE_UNM:
        result.problems.append(
            f"{who}: 0x6076 motor rated torque {rated} µNm differs from 0x3001:01 x 0x3001:05 / 1000 = "
            f"{current} x {kt} / 1000 = {current * kt / 1000.0:g} µNm (a profile cannot hold it)")


def analyse(readings: list[DriveReading], profile: Profile) -> Commissioning:
    """Missing drives, per-drive problems, agreement across drives, and what differs from the profile."""
    result = Commissioning(readings)
    result.missing = [r.error for r in readings if r.error is not None]
    answered = [r for r in readings if r.answered]
    for r in answered:
        _check_drive(result, r)
    if not answered:
        return result
    for read in READS:
        if read.compare:
            _agreement(result, read)
    if "revision" not in result.agreed:
        result.notes.append("a profile written from these drives accepts any revision (revision: null)")
    ident = profile.can.drive
    for read in READS:
        if read.field is None or not read.take or read.key not in result.agreed:
            continue
        want, found = getattr(ident, read.field).value, result.agreed[read.key]
        if found is not None and (want is None or round(float(want)) != found):
            result.changes.append(f"can.drive.{read.field} ({where(read)}): profile {fmt_value(read, want)}, "
                                  f"drives {fmt_value(read, found)}")
    return result


def commission(network: canopen.Network, profile: Profile, timeout_s: float | None = None) -> Commissioning:
    """Read every drive of the profile (in drivetrain order) and analyse the answers; writes nothing."""
    timeout = profile.can.sdo_timeout_s.value if timeout_s is None else timeout_s
    readings = [read_drive(network, d.node_id.value, d.drivetrain, timeout)
                for d in sorted(profile.drivetrains, key=lambda d: d.drivetrain)]
    return analyse(readings, profile)


def profile_updates(result: Commissioning, date: str) -> dict[str, tuple[int | None, str, bool]]:
    """``can.drive`` field -> (value, source, hex) for a profile written from the drives."""
    nodes = [r.node_id for r in result.readings if r.answered]
    source = f"drive: read from node {nodes[0]} on {date}"
    if len(nodes) > 1:
        source += f" (nodes {', '.join(map(str, nodes[1:]))} agree)"
    updates: dict[str, tuple[int | None, str, bool]] = {}
    for read in READS:
        if read.field is None or not read.take:
            continue
        if read.key in result.agreed:
            updates[read.field] = (result.agreed[read.key], source, read.hex)
        elif read.key == "revision":
            revs = ", ".join(f"node {r.node_id} {fmt_value(read, r.values.get('revision'))}" for r in result.readings)
            updates[read.field] = (None, f"drive: revisions differ ({revs}) on {date}; any accepted", read.hex)
    return updates
