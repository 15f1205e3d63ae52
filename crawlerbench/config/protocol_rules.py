"""The profile's cross-field rules that come from CANopen (CiA 301/402) and the EPOS4: one function each.

They return ``(path, expected, found)`` items (paths relative to the profile), so the schema reports
every broken rule at once, each on the field at fault. The config layer is the bottom layer, so the
few protocol numbers needed here are spelled out (the same facts as ``protocol/`` and
/work/shared/spec/can.md).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from .common import Shown

if TYPE_CHECKING:
    from .profile import Profile

Item = tuple[str, str, Any]

# A consumer timeout must outlast two producer periods (one lost frame) plus scheduling jitter of a
# non-real-time kernel; the master's heartbeat goes out from the loop, in whole loop periods.
HEARTBEAT_JITTER_MS = 10.0
# A silent master must stop the motors within this: the drive's consumer timeout is the whole reaction.
DRIVE_CONSUMER_MAX_MS = 1000.0
# Without a TPDO for this long the master stops: the loop must not command a drive it cannot hear.
STALE_MAX_MS = 1000.0
TORQUE_LIMIT_PERMILLE = 2000  # 0x6071 target torque limits in maxon's DCF (±2000 ‰ of 0x6076)
COMM_LOSS_ACTIONS = {1: "fault", 2: "disable voltage", 3: "quick stop"}  # 0x6007; 0 = no action
# Bus load of the cyclic traffic (the same numbers as protocol/busload.py; a test keeps them equal): a CAN
# 2.0A frame is 47 + 8 DLC bits, stuffing adds up to 20 %; per cycle one SYNC and, per drive, RPDO1 (5 B),
# TPDO1 (5 B) and TPDO2 (8 B); the IMU one 8-byte frame per sample.
FRAME_BITS = 47
CYCLE_PDO_BYTES = (5, 5, 8)
STUFFING_WORST = 1.2
MAX_BUS_LOAD = 0.8
GLOBAL_COB_IDS = {0x000: "NMT", 0x080: "SYNC", 0x100: "TIME", 0x7E4: "LSS response", 0x7E5: "LSS request"}


def node_cob_ids(node: int) -> dict[int, str]:
    """The predefined connection set of one node: EMCY, 4 TPDOs, 4 RPDOs, SDO both ways, heartbeat."""
    ids = {0x080 + node: "EMCY", 0x580 + node: "SDO response", 0x600 + node: "SDO request",
           0x700 + node: "heartbeat"}
    for i in range(4):
        ids[0x180 + 0x100 * i + node] = f"TPDO{i + 1}"
        ids[0x200 + 0x100 * i + node] = f"RPDO{i + 1}"
    return ids


def loop_period_ms(profile: Profile) -> float:
    return 1000.0 / profile.controllers.rate_hz.value


def _nodes(profile: Profile) -> list[tuple[str, int, str]]:
    nodes = [(f"drivetrains.{i}.node_id.value", d.node_id.value, f"drivetrain {d.drivetrain}")
             for i, d in enumerate(profile.drivetrains)]
    nodes.append(("can.imu_node_id.value", profile.can.imu_node_id.value, "the IMU"))
    nodes.append(("can.master_node_id.value", profile.can.master_node_id.value, "the master"))
    return nodes


def node_id_problems(profile: Profile) -> list[Item]:
    """Drives, IMU and master each on their own node ID (a shared ID mixes their heartbeats and SDOs)."""
    items: list[Item] = []
    seen: dict[int, str] = {}
    for path, node, label in _nodes(profile):
        if node in seen:
            items.append((path, f"a node ID no other node uses ({seen[node]} has node {node})", node))
        else:
            seen[node] = label
    return items


def imu_cob_id_problems(profile: Profile) -> list[Item]:
    """The IMU's frames must not look like any other node's (a frame at 0x701 would be the master's
    heartbeat to the drives): an 11-bit ID, not NMT/SYNC/TIME/LSS, none of the drives' or the master's
    predefined IDs, and of the IMU's own only its TPDOs."""
    can_id = profile.can.imu.can_id
    expected = "an 11-bit COB-ID (0x001..0x7FF) that no other node uses"
    if not 0x001 <= can_id <= 0x7FF:
        return [("can.imu.can_id", expected, Shown(f"{can_id:#x}"))]
    if can_id in GLOBAL_COB_IDS:
        return [("can.imu.can_id", expected, Shown(f"{can_id:#05x} ({GLOBAL_COB_IDS[can_id]})"))]
    imu = profile.can.imu_node_id.value
    for _, node, label in _nodes(profile):
        owner = node_cob_ids(node).get(can_id)
        if owner is None or (node == imu and label == "the IMU" and owner.startswith("TPDO")):
            continue
        return [("can.imu.can_id", expected, Shown(f"{can_id:#05x} ({owner} of {label}, node {node})"))]
    return []


def heartbeat_problems(profile: Profile) -> list[Item]:
    """Each consumer timeout outlasts two producer periods + jitter, so one lost or late heartbeat does not
    stop the run; the master's heartbeat goes out from the loop, so its period counts in whole loop
    periods. The drives' timeout stops them within DRIVE_CONSUMER_MAX_MS of a silent master."""
    c = profile.can
    loop_ms = loop_period_ms(profile)
    master_ms = math.ceil(c.master_heartbeat_ms.value / loop_ms - 1e-9) * loop_ms
    items: list[Item] = []
    pairs = (("drive_consumer_timeout_ms", c.drive_consumer_timeout_ms.value,
              f"master_heartbeat_ms ({c.master_heartbeat_ms.value:g} ms, sent on a {loop_ms:g} ms loop cycle: "
              f"{master_ms:g} ms)", master_ms),
             ("master_consumer_timeout_ms", c.master_consumer_timeout_ms.value,
              f"drive_heartbeat_ms ({c.drive_heartbeat_ms.value:g} ms)", c.drive_heartbeat_ms.value))
    for name, timeout, producer, period in pairs:
        need = 2 * period + HEARTBEAT_JITTER_MS
        if timeout < need:
            items.append((f"can.{name}.value", f"at least 2 x {producer} + {HEARTBEAT_JITTER_MS:g} ms jitter = "
                          f"{need:g} ms, so one lost or late heartbeat does not stop the run", timeout))
    if c.drive_consumer_timeout_ms.value > DRIVE_CONSUMER_MAX_MS:
        items.append(("can.drive_consumer_timeout_ms.value", f"at most {DRIVE_CONSUMER_MAX_MS:g} ms, so a "
                      "silent master stops the drives within a second", c.drive_consumer_timeout_ms.value))
    stale_ms = c.stale_cycles.value * loop_ms
    if stale_ms > STALE_MAX_MS:
        items.append(("can.stale_cycles.value", f"at most {int(STALE_MAX_MS // loop_ms)} cycles "
                      f"({STALE_MAX_MS:g} ms at the {profile.controllers.rate_hz.value:g} Hz loop)",
                      c.stale_cycles.value))
    return items


def comm_loss_problems(profile: Profile) -> list[Item]:
    action = profile.can.drive.comm_loss_action.value
    if action not in COMM_LOSS_ACTIONS:
        choices = ", ".join(f"{k} ({v})" for k, v in COMM_LOSS_ACTIONS.items())
        return [("can.drive.comm_loss_action.value", f"an 0x6007 action that stops the drive when the master "
                 f"falls silent: {choices}", Shown(f"{action}" + (" (no action)" if action == 0 else "")))]
    return []


def bus_load(rate_hz: float, bitrate: float, imu_rate_hz: float, drives: int = 3) -> float:
    """Worst-case share of the bus the cyclic traffic takes (1.0 = saturated)."""
    cycle = FRAME_BITS + drives * sum(FRAME_BITS + 8 * n for n in CYCLE_PDO_BYTES)
    return (rate_hz * cycle + imu_rate_hz * (FRAME_BITS + 64)) * STUFFING_WORST / bitrate


def bus_load_problems(profile: Profile) -> list[Item]:
    rate = profile.controllers.rate_hz.value
    bitrate = profile.can.bitrate.value
    imu = profile.sensors.imu_rate_hz.value
    load = bus_load(rate, bitrate, imu)
    if load <= MAX_BUS_LOAD:
        return []
    per_hz = bus_load(1.0, bitrate, 0.0)
    top = max(0.0, (MAX_BUS_LOAD - bus_load(0.0, bitrate, imu)) / per_hz)
    return [("controllers.rate_hz.value", f"a rate up to {top:.0f} Hz (bus load <= {MAX_BUS_LOAD:.0%}): {rate:g} Hz "
             f"needs {load:.0%} of a {bitrate / 1e6:g} Mbit/s bus (worst case)", rate)]


def can_problems(profile: Profile) -> list[Item]:
    return (node_id_problems(profile) + imu_cob_id_problems(profile) + heartbeat_problems(profile)
            + comm_loss_problems(profile) + bus_load_problems(profile))


def drive_peak_nm(profile: Profile) -> float:
    """What one drive can put on its wheel: the motor's maximum, and no more than 0x6071's ±2000 ‰ of
    the rated torque (0x6076) through the gears."""
    gear = profile.drive.gear_internal.value * profile.drive.gear_shaft.value
    permille_nm = TORQUE_LIMIT_PERMILLE * profile.can.drive.motor_rated_torque_unm.value * 1e-9 * gear
    return min(profile.drive.torque_max_nm.value, permille_nm)


def torque_problems(profile: Profile) -> list[Item]:
    """A setup's limit above what the drive can give would be clamped on the wire without a word."""
    peak = drive_peak_nm(profile)
    items: list[Item] = []
    for name, setup in profile.setups.items():
        if setup.torque_limit_nm.value > peak * (1 + 1e-9):
            items.append((f"setups.{name}.torque_limit_nm.value", f"at most {peak:.4g} Nm, what the drive can give "
                          f"(drive.torque_max_nm {profile.drive.torque_max_nm.value:g} Nm, and {TORQUE_LIMIT_PERMILLE}"
                          " ‰ of can.drive.motor_rated_torque_unm through the gears)", setup.torque_limit_nm.value))
    return items
