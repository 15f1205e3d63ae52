"""The SocketCAN path for real, across processes on vcan0 (the vcan tier: `make test-vcan`).

Independent of the bench's own master and plant: python-can's socketcan bus echoing frames between two
processes, a canopen SDO server (LocalNode) in one process and client (RemoteNode) in another, and a
lock-step SYNC/PDO exchange logged to a candump file with can.Logger, read back frame for frame with
can.LogReader and checked with crawlerbench.protocol.trace_check. Timeouts are generous: inside the VM Python
runs about 12x slower than on the host.
"""

from __future__ import annotations

import math
import os
import re
import select
import struct
import subprocess
import sys
import threading
import time

import can
import pytest

from crawlerbench.protocol.trace_check import TracePlan, check_trace

pytestmark = [pytest.mark.vcan, pytest.mark.timeout(240)]

READY_TIMEOUT_S = 90.0  # a child's imports inside the VM take seconds


class Child:
    """A child python process running ``code``; it prints READY once its bus is open."""

    def __init__(self, code: str, *args: str) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", code, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=env,
        )
        self.lines: list[str] = []

    def wait_for(self, word: str, timeout: float = READY_TIMEOUT_S) -> None:
        deadline = time.monotonic() + timeout
        assert self.proc.stdout is not None
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"child did not print {word} within {timeout} s; output so far: {self.lines}")
            ready, _, _ = select.select([self.proc.stdout], [], [], left)
            if not ready:
                continue
            line = self.proc.stdout.readline().decode(errors="replace")
            if not line:
                rc = self.proc.wait()
                raise AssertionError(f"child exited ({rc}) before printing {word}; output: {self.lines}")
            self.lines.append(line.rstrip("\n"))
            if line.split()[:1] == [word]:
                return

    def finish(self, timeout: float = 60.0) -> tuple[int, list[str]]:
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        self.lines += out.decode(errors="replace").splitlines()
        return self.proc.returncode, self.lines

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


# ---- python-can socketcan across two processes ----------------------------------------------------

ECHO_CHILD = r"""
import sys, can
channel, count = sys.argv[1], int(sys.argv[2])
with can.Bus(interface="socketcan", channel=channel) as bus:
    print("READY", flush=True)
    for _ in range(count):
        m = bus.recv(timeout=60)
        if m is None:
            sys.exit("echo child: no frame within 60 s")
        bus.send(can.Message(arbitration_id=m.arbitration_id + 1, is_extended_id=m.is_extended_id,
                             data=bytes(reversed(m.data))))
    print("DONE", count, flush=True)
"""


def _frames(n: int) -> list[can.Message]:
    out = []
    for k in range(n):
        ext = k % 3 == 2
        cob = (0x1ABC000 if ext else 0x100) + 2 * k  # even ids: the echo is id + 1
        dlc = k % 9
        out.append(can.Message(arbitration_id=cob, is_extended_id=ext, data=bytes((k + i) & 0xFF for i in range(dlc))))
    return out


def _assert_echo(sent: can.Message, got: can.Message | None, channel: str) -> None:
    assert got is not None, f"no echo of 0x{sent.arbitration_id:X}"
    assert got.arbitration_id == sent.arbitration_id + 1
    assert got.is_extended_id == sent.is_extended_id
    assert got.dlc == sent.dlc and bytes(got.data) == bytes(reversed(sent.data))
    assert got.channel == channel
    assert abs(got.timestamp - time.time()) < 60  # kernel wall-clock timestamps


def test_socketcan_frames_cross_processes(vcan_channel):
    lockstep, burst = _frames(64), _frames(64)
    with can.Bus(interface="socketcan", channel=vcan_channel) as bus:
        child = Child(ECHO_CHILD, vcan_channel, str(len(lockstep) + len(burst)))
        try:
            child.wait_for("READY")
            for m in lockstep:  # one at a time: send, wait for the echo
                bus.send(m)
                _assert_echo(m, bus.recv(timeout=10), vcan_channel)
            for m in burst:  # all at once, then the echoes in order
                bus.send(m)
            for m in burst:
                _assert_echo(m, bus.recv(timeout=10), vcan_channel)
            assert bus.recv(timeout=0.2) is None  # nothing else on the bus
            rc, lines = child.finish()
        finally:
            child.kill()
    assert rc == 0, lines
    assert f"DONE {len(lockstep) + len(burst)}" in lines


# ---- canopen SDO: LocalNode server in one process, RemoteNode client in another -------------------

OD_CODE = r"""
import canopen
from canopen.objectdictionary import ODVariable, datatypes

def make_od():
    od = canopen.ObjectDictionary()
    def var(name, index, dtype, default, access="rw"):
        v = ODVariable(name, index, 0)
        v.data_type, v.access_type, v.default = dtype, access, default
        od.add_object(v)
    var("Device type", 0x1000, datatypes.UNSIGNED32, 0x00020192, "ro")
    var("Manufacturer device name", 0x1008, datatypes.VISIBLE_STRING, "crawlerbench vcan SDO server", "const")
    var("Setpoint", 0x2000, datatypes.INTEGER32, -7)
    var("Note", 0x2001, datatypes.VISIBLE_STRING, "")
    var("Shutdown", 0x2002, datatypes.UNSIGNED8, 0)
    return od
"""

SDO_SERVER_CHILD = (
    OD_CODE
    + r"""
import sys, threading, time
channel, node_id = sys.argv[1], int(sys.argv[2])
net = canopen.Network()
net.connect(interface="socketcan", channel=channel)
node = canopen.LocalNode(node_id, make_od())
net.add_node(node)
done, writes = threading.Event(), []
def on_write(index, subindex, od, data):
    writes.append((index, subindex, bytes(data)))
    if index == 0x2002:
        done.set()
node.add_write_callback(on_write)
print("READY", flush=True)
ok = done.wait(180)
time.sleep(1.0)  # let the server send its last response before the bus closes
for index, subindex, data in writes:
    print("WROTE 0x%04X %d %s" % (index, subindex, data.hex()), flush=True)
net.disconnect()
sys.exit(0 if ok else "sdo child: no write to 0x2002 within 180 s")
"""
)

SDO_NODE = 0x25


def test_canopen_sdo_across_processes(vcan_channel):
    import canopen
    from canopen.sdo.exceptions import SdoAbortedError

    ns: dict = {}
    exec(OD_CODE, ns)
    net = canopen.Network()
    net.connect(interface="socketcan", channel=vcan_channel)
    child = Child(SDO_SERVER_CHILD, vcan_channel, str(SDO_NODE))
    try:
        node = canopen.RemoteNode(SDO_NODE, ns["make_od"]())
        net.add_node(node)
        node.sdo.RESPONSE_TIMEOUT = 5.0
        child.wait_for("READY")

        assert node.sdo.upload(0x1000, 0) == struct.pack("<I", 0x00020192)  # expedited upload
        assert node.sdo["Manufacturer device name"].raw == "crawlerbench vcan SDO server"  # segmented upload
        assert node.sdo["Setpoint"].raw == -7  # the server's default
        node.sdo["Setpoint"].raw = 123456  # expedited download
        assert node.sdo["Setpoint"].raw == 123456
        note = "a segmented download of forty-odd bytes over vcan0"
        node.sdo["Note"].raw = note  # segmented download
        assert node.sdo["Note"].raw == note
        with pytest.raises(SdoAbortedError) as missing:
            node.sdo.upload(0x2FFF, 0)
        assert missing.value.code == 0x06020000  # object does not exist
        with pytest.raises(SdoAbortedError) as readonly:
            node.sdo.download(0x1000, 0, b"\0\0\0\0")
        assert readonly.value.code == 0x06010002  # read-only
        node.sdo["Shutdown"].raw = 1
        rc, lines = child.finish()
    finally:
        child.kill()
        net.disconnect()
    assert rc == 0, lines
    assert "WROTE 0x2000 0 40e20100" in lines  # 123456 little-endian, as the server received it
    assert f"WROTE 0x2001 0 {note.encode().hex()}" in lines
    assert "WROTE 0x2002 0 01" in lines


# ---- a lock-step SYNC / PDO exchange, logged to candump and read back frame for frame ------------

PLANT_CHILD = r"""
import struct, sys, can
channel, imu_id, cycles = sys.argv[1], int(sys.argv[3], 0), int(sys.argv[4])
nodes = [int(n) for n in sys.argv[2].split(",")]
sync_only = [{"can_id": 0x080, "can_mask": 0x7FF, "extended": False}]
with can.Bus(interface="socketcan", channel=channel, can_filters=sync_only) as bus:
    print("READY", flush=True)
    for k in range(cycles):
        m = bus.recv(timeout=60)
        if m is None or m.arbitration_id != 0x080 or m.dlc != 0:
            sys.exit(f"plant child: expected SYNC, got {m}")
        for n in nodes:
            bus.send(can.Message(arbitration_id=0x180 + n, is_extended_id=False,
                                 data=struct.pack("<HhB", 0x0637, k, 10)))      # statusword, velocity, mode
            bus.send(can.Message(arbitration_id=0x280 + n, is_extended_id=False,
                                 data=struct.pack("<ii", 1000 * k + n, -k)))   # position, torque
        if k % 2 == 0:
            bus.send(can.Message(arbitration_id=imu_id, is_extended_id=False, data=struct.pack("<f", 0.01 * k)))
    print("DONE", cycles, flush=True)
"""

NODES = (5, 6, 7)
IMU_ID = 0x180 + 120
PERIOD_S = 0.05
CYCLES = 30
CANDUMP_LINE = re.compile(r"^\(\d+\.\d{6}\) (\S+) ([0-9A-F]{3}|[0-9A-F]{8})#([0-9A-F]{2})*( [RT])?$")


class _Collect(can.Listener):
    def __init__(self) -> None:
        self.frames: list[can.Message] = []
        self.lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        with self.lock:
            self.frames.append(msg)

    def count(self) -> int:
        with self.lock:
            return len(self.frames)


def test_candump_trace_of_a_lockstep_exchange(vcan_channel, tmp_path):
    trace = tmp_path / "lockstep.log"
    per_cycle = 1 + 3 * len(NODES)
    expected_total = CYCLES * per_cycle + math.ceil(CYCLES / 2)
    collect = _Collect()
    logger = can.Logger(str(trace))  # .log: candump format (CanutilsLogWriter)
    with (
        can.Bus(interface="socketcan", channel=vcan_channel) as tap,  # sees both processes' frames
        can.Bus(interface="socketcan", channel=vcan_channel) as master,
    ):
        notifier = can.Notifier(tap, [logger, collect])
        child = Child(PLANT_CHILD, vcan_channel, ",".join(map(str, NODES)), hex(IMU_ID), str(CYCLES))
        try:
            child.wait_for("READY")
            t0 = time.monotonic() + 0.1
            for k in range(CYCLES):
                time.sleep(max(0.0, t0 + k * PERIOD_S - time.monotonic()))
                master.send(can.Message(arbitration_id=0x080, is_extended_id=False, data=b""))  # SYNC
                want = 2 * len(NODES) + (1 if k % 2 == 0 else 0)
                for _ in range(want):  # lock-step: the plant's answers, then the commands
                    got = master.recv(timeout=10)
                    assert got is not None, f"cycle {k}: the plant did not answer"
                for n in NODES:
                    master.send(
                        can.Message(
                            arbitration_id=0x200 + n,
                            is_extended_id=False,
                            data=struct.pack("<Hhb", 0x000F, 100 * k, 10),
                        )
                    )  # RPDO1: 5 bytes
            deadline = time.monotonic() + 10
            while collect.count() < expected_total and time.monotonic() < deadline:
                time.sleep(0.02)
            rc, lines = child.finish()
        finally:
            child.kill()
            notifier.stop()
            logger.stop()
    assert rc == 0, lines
    assert collect.count() == expected_total

    # the file is candump -l text, and can.LogReader gives back exactly the frames that were on the wire
    text_lines = trace.read_text().splitlines()
    assert len(text_lines) == expected_total
    bad = [ln for ln in text_lines if not CANDUMP_LINE.match(ln) or CANDUMP_LINE.match(ln).group(1) != vcan_channel]
    assert not bad, bad[:5]
    with can.LogReader(str(trace)) as reader:
        back = list(reader)
    assert len(back) == len(collect.frames)
    for i, (a, b) in enumerate(zip(collect.frames, back, strict=True)):
        assert (b.arbitration_id, b.is_extended_id, b.dlc, bytes(b.data)) == (
            a.arbitration_id,
            a.is_extended_id,
            a.dlc,
            bytes(a.data),
        ), f"frame #{i}: {a} != {b}"
        assert abs(b.timestamp - a.timestamp) <= 1e-6, f"frame #{i}: timestamp {a.timestamp} != {b.timestamp}"
        assert b.channel == vcan_channel

    # and the checker finds the exchange conforming, frame by frame, cycle by cycle ...
    plan = TracePlan(
        node_ids=NODES,
        sync_period_s=PERIOD_S,
        imu_id=IMU_ID,
        imu_dlc=4,
        sync_tolerance=0.10,
        pdo_per_sync=True,
        reorder_tolerance_s=PERIOD_S / 2,  # the VM's vCPUs deliver frames a few ms out of order at times
    )
    assert check_trace(back, plan) == []
    # ... while a plan with another node set (a master configured for the wrong drive) does not
    wrong = check_trace(back, TracePlan(node_ids=(5, 6, 8), sync_period_s=PERIOD_S, imu_id=IMU_ID))
    assert any("unexpected COB-ID 0x187" in v for v in wrong) and any("no RPDO1 of node 8" in v for v in wrong)
