"""The in-process lock-step bus: frames handed to the other ends in the sender's thread, or queued."""

from __future__ import annotations

import threading

import can
import canopen
import pytest

from crawlerbench.bus import BusSettings, open_bus
from crawlerbench.bus.inprocess import InProcessBus, connect

pytestmark = pytest.mark.timeout(20)


class Collect(can.Listener):
    def __init__(self) -> None:
        self.got: list[tuple[can.Message, int]] = []

    def on_message_received(self, msg: can.Message) -> None:
        self.got.append((msg, threading.get_ident()))


class Broken(can.Listener):
    def on_message_received(self, msg: can.Message) -> None:
        raise RuntimeError("receiver bug")


def test_frames_reach_attached_listeners_in_the_senders_thread_and_queue_elsewhere() -> None:
    a, b, c = (InProcessBus(channel="cb-inproc-1") for _ in range(3))
    try:
        seen = Collect()
        b.attach([seen])
        a.send(can.Message(arbitration_id=0x205, data=b"\x0f\x00\x10\x01\x0a", is_extended_id=False))
        [(msg, thread)] = seen.got  # delivered before send() returned, in this thread
        assert thread == threading.get_ident()
        assert (msg.arbitration_id, bytes(msg.data), msg.dlc, msg.is_rx) == (0x205, b"\x0f\x00\x10\x01\x0a", 5, True)
        assert msg.channel == "cb-inproc-1" and msg.timestamp > 0
        queued = c.recv(timeout=0.5)  # an end with nothing attached is a plain python-can bus
        assert queued is not None and queued.arbitration_id == 0x205
        assert a.recv(timeout=0.0) is None, "a sender does not hear itself"
        queued.data[0] = 0xFF  # each end gets its own copy
        assert msg.data[0] == 0x0F
    finally:
        for bus in (a, b, c):
            bus.shutdown()


def test_a_failing_listener_never_reaches_the_sender_nor_the_next_listener() -> None:
    a, b = InProcessBus(channel="cb-inproc-2"), InProcessBus(channel="cb-inproc-2")
    try:
        seen = Collect()
        b.attach([Broken(), seen])
        a.send(can.Message(arbitration_id=0x80, data=b"", is_extended_id=False))
        assert len(seen.got) == 1 and b.listener_errors == 1
    finally:
        a.shutdown()
        b.shutdown()


def test_a_shut_down_end_gets_nothing_and_cannot_send() -> None:
    a, b = InProcessBus(channel="cb-inproc-3"), InProcessBus(channel="cb-inproc-3")
    seen = Collect()
    b.attach([seen])
    b.shutdown()
    a.send(can.Message(arbitration_id=0x80, data=b"", is_extended_id=False))
    assert seen.got == []
    with pytest.raises(can.CanOperationError):
        b.send(can.Message(arbitration_id=0x80, data=b"", is_extended_id=False))
    a.shutdown()


def test_open_bus_builds_it_and_canopen_sdo_works_without_a_notifier_thread() -> None:
    settings = BusSettings("inprocess", "cb-inproc-4", 1_000_000)
    server_bus, client_bus = open_bus(settings), open_bus(settings)
    assert isinstance(server_bus, InProcessBus)
    threads = threading.active_count()
    server, client = canopen.Network(server_bus), canopen.Network(client_bus)
    try:
        od = canopen.ObjectDictionary()
        var = canopen.objectdictionary.ODVariable("device type", 0x1000, 0)
        var.data_type = canopen.objectdictionary.UNSIGNED32
        var.default = 0x00020192
        od.add_object(var)
        server.add_node(canopen.LocalNode(5, od))
        remote = client.add_node(canopen.RemoteNode(5, canopen.ObjectDictionary()))
        connect(server)
        connect(client)
        assert server.notifier is None and client.notifier is None
        assert threading.active_count() == threads, "no Notifier thread on either end"
        # request and response both travel in this thread: the answer is queued before upload() waits
        assert int.from_bytes(remote.sdo.upload(0x1000, 0), "little") == 0x00020192
    finally:
        server.disconnect()
        client.disconnect()
