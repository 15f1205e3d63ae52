"""Who is on the bus: listen for heartbeats / boot-ups, ask the profile's nodes (or every ID 1..127)
for 0x1000 by SDO, paced so the transmit queue takes it (``bus/pacing.py``), then read 0x1018:01..03
from each node that answered; classify (EPOS4 / IMU / unknown) and compare with the profile.
Everything is bounded by ``timeout_s`` plus the pacing; nothing is written to any node.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import asdict, dataclass, field

import canopen
from canopen.sdo.exceptions import SdoError

from ..bus.pacing import retry_on_full_queue, send_paced
from ..config.profile import Profile
from ..protocol import cobid, nmt
from ..protocol import objects as od
from ..protocol.sdo import UPLOAD_DEVICE_TYPE


@dataclass
class ProbedNode:
    """One node seen on the bus; ``matches`` is None for nodes the profile does not name."""

    node_id: int
    kind: str = "unknown"  # "EPOS4", "IMU", "unknown"
    device_type: int | None = None
    vendor_id: int | None = None
    product_code: int | None = None
    revision: int | None = None
    nmt_state: str | None = None
    expected: str | None = None  # what the profile expects at this ID
    matches: bool | None = None
    note: str = ""


@dataclass
class ProbeResult:
    nodes: list[ProbedNode] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)  # profile nodes not found / not matching
    asked: list[int] = field(default_factory=list)  # node IDs sent an SDO request
    send_retries: int = 0  # sends that found the transmit queue full and were retried

    @property
    def complete(self) -> bool:
        return not self.missing

    def to_dict(self) -> dict:
        return {"complete": self.complete, "missing": self.missing, "asked": self.asked,
                "send_retries": self.send_retries, "nodes": [asdict(n) for n in self.nodes]}


class _Listener:
    """Collects heartbeats, SDO 0x1000 answers and IMU frames on the notifier thread."""

    def __init__(self, network: canopen.Network, imu_can_id: int):
        self.network = network
        self.lock = threading.Lock()
        self.nmt: dict[int, int] = {}
        self.device_type: dict[int, int | None] = {}
        self.imu_can_id = imu_can_id
        self.imu_frames = 0
        self._subs: list[tuple[int, object]] = []
        for n in range(1, 128):
            self._sub(cobid.COB_HEARTBEAT + n, self._on_heartbeat)
            self._sub(cobid.COB_SDO_TX + n, self._on_sdo)
        self._sub(imu_can_id, self._on_imu)

    def _sub(self, can_id: int, cb: object) -> None:
        self.network.subscribe(can_id, cb)  # type: ignore[arg-type]
        self._subs.append((can_id, cb))

    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if data:
            with self.lock:
                self.nmt[can_id - cobid.COB_HEARTBEAT] = data[0] & 0x7F

    def _on_sdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        node_id = can_id - cobid.COB_SDO_TX
        value = None
        if len(data) == 8 and data[0] & 0xE0 == 0x40 and data[1:4] == b"\x00\x10\x00" and data[0] & 0x02:
            value = struct.unpack_from("<I", data, 4)[0]
        with self.lock:
            if node_id not in self.device_type or value is not None:
                self.device_type[node_id] = value

    def _on_imu(self, can_id: int, data: bytearray, timestamp: float) -> None:
        with self.lock:
            self.imu_frames += 1

    def close(self) -> None:
        for can_id, cb in self._subs:
            if can_id in self.network.subscribers and cb in self.network.subscribers[can_id]:
                self.network.unsubscribe(can_id, cb)  # type: ignore[arg-type]


def _read_u32(network: canopen.Network, node_id: int, sub: int, timeout_s: float) -> int | None:
    client = canopen.sdo.SdoClient(cobid.COB_SDO_RX + node_id, cobid.COB_SDO_TX + node_id, canopen.ObjectDictionary())
    client.network = network
    client.RESPONSE_TIMEOUT = timeout_s
    client.MAX_RETRIES = 1  # one attempt; canopen 2.4.1 loops forever on 0
    network.subscribe(client.tx_cobid, client.on_response)
    try:
        data, _ = retry_on_full_queue(lambda: client.upload(od.IDENTITY, sub), f"node {node_id}: SDO 0x1018:{sub:02X}")
        return struct.unpack_from("<I", data + bytes(4))[0]
    except SdoError:
        return None
    finally:
        network.unsubscribe(client.tx_cobid, client.on_response)


def _bitrate(network: canopen.Network, profile: Profile) -> int:
    settings = getattr(network, "settings", None)
    return getattr(settings, "bitrate", None) or profile.can.bitrate.value


def _ask(network: canopen.Network, node_ids: list[int], bitrate: int) -> int:
    """SDO upload of 0x1000 to each node, paced; returns the retries (BusSendError on a bus error)."""
    def send(n: int):
        return lambda: network.send_message(cobid.COB_SDO_RX + n, UPLOAD_DEVICE_TYPE)
    return send_paced(((f"SDO request to node {n}", send(n)) for n in node_ids), bitrate)


@dataclass
class _Heard:
    """What the listener collected while the probe listened."""

    nmt: dict[int, int]
    types: dict[int, int | None]
    imu_frames: int


def probe(network: canopen.Network, profile: Profile, timeout_s: float = 1.0, all_ids: bool = False) -> ProbeResult:
    """Scan the bus for about ``timeout_s`` (plus short identity reads of the nodes that answered).

    By default only the profile's drives and IMU are asked; ``all_ids`` asks 1..127. Heartbeats of any
    node are listened for either way. Raises ``BusSendError`` (one line) when the bus refuses frames.
    """
    expect: dict[int, str] = {d.node_id.value: f"EPOS4 (drivetrain {d.drivetrain})" for d in profile.drivetrains}
    imu_id = profile.can.imu_node_id.value
    expect[imu_id] = "IMU"
    asked = list(range(1, 128)) if all_ids else sorted(expect)
    listener = _Listener(network, profile.can.imu.can_id)
    try:
        retries = _ask(network, asked, _bitrate(network, profile))
        time.sleep(timeout_s)
        with listener.lock:
            heard = _Heard(dict(listener.nmt), dict(listener.device_type), listener.imu_frames)
    finally:
        listener.close()
    read_timeout = min(0.2, max(0.02, timeout_s / 5))
    result = ProbeResult(asked=asked, send_retries=retries)
    seen = set(heard.nmt) | set(heard.types) | ({imu_id} if heard.imu_frames else set())
    for node_id in sorted(seen):
        node = _describe(network, node_id, heard, profile, read_timeout)
        node.expected = expect.get(node_id)
        _judge(node, heard, profile)
        result.nodes.append(node)
    found = {n.node_id: n for n in result.nodes}
    for node_id, what in sorted(expect.items()):
        n = found.get(node_id)
        if n is None:
            result.missing.append(f"node {node_id}: {what} not found")
        elif not n.matches:
            result.missing.append(f"node {node_id}: {what} does not match ({n.note})")
    return result


def _describe(network: canopen.Network, node_id: int, heard: _Heard, profile: Profile, read_timeout: float
              ) -> ProbedNode:
    """Identity (for nodes that answered the SDO) and kind of one node that was heard."""
    node = ProbedNode(node_id=node_id, device_type=heard.types.get(node_id))
    state = heard.nmt.get(node_id)
    node.nmt_state = nmt.NMT_STATE_NAMES.get(state, f"0x{state:02X}") if state is not None else None
    if node_id in heard.types:
        node.vendor_id = _read_u32(network, node_id, 1, read_timeout)
        node.product_code = _read_u32(network, node_id, 2, read_timeout)
        node.revision = _read_u32(network, node_id, 3, read_timeout)
    imu = profile.can.imu
    if node.device_type == od.DEVICE_TYPE_CIA402_SERVO and node.vendor_id == od.VENDOR_MAXON:
        node.kind = "EPOS4"
    elif node_id == profile.can.imu_node_id.value:
        node.kind = "IMU"
        node.note = f"{heard.imu_frames} frame(s) at 0x{imu.can_id:03X}" if heard.imu_frames else "no rate frames"
    return node


def _judge(node: ProbedNode, heard: _Heard, profile: Profile) -> None:
    """``matches`` and ``note`` for a node the profile names (left None for others)."""
    if node.expected is None:
        return
    ident = profile.can.drive
    if node.expected.startswith("EPOS4"):
        problems = []
        if node.kind != "EPOS4":
            problems.append("not an EPOS4")
        elif node.product_code != ident.product_code.value:
            want = ident.product_code.value
            problems.append(f"product 0x{node.product_code or 0:08X}, expected 0x{want:08X}")
        elif ident.revision.value is not None and node.revision != ident.revision.value:
            problems.append(f"revision 0x{node.revision or 0:08X}, expected 0x{ident.revision.value:08X}")
        node.matches = not problems
        node.note = "; ".join(problems)
        return
    node.matches = True  # the IMU was heard (SDO, heartbeat or rate frames), or it would not be listed
    if not heard.imu_frames:
        imu = profile.can.imu
        node.note = f"no frames at 0x{imu.can_id:03X} (framing {imu.kind})"
