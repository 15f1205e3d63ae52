"""The simulated drives' TPDOs come from precomputed structs; they must say what the object dictionary
(SDO) says, for the default plan and after a remap."""

from __future__ import annotations

import struct
import time

import pytest
from sim_helpers import capture, enable_by_sdo, make_plant, master_network, remote, unique_channel, wait_until

from crawlerbench.protocol import cobid
from crawlerbench.protocol import objects as eo

pytestmark = pytest.mark.timeout(30)


def _slow_path(drive, tpdo) -> bytes:
    """The object dictionary's bytes for the TPDO's entries (canopen LocalNode.get_data)."""
    return b"".join(drive.node.get_data(i, s)[: bits // 8] for i, s, bits in tpdo.entries)


def test_tpdo_bytes_equal_the_object_dictionary_and_sdo(profile, nom):
    ch = unique_channel()
    net = master_network(ch)
    cap = capture(net)
    plant = make_plant(profile, nom, ch).start()
    try:
        node = remote(net, profile, 5)
        enable_by_sdo(node, torque_permille=-437)
        net.send_message(0, bytes([0x01, 0]))  # NMT start all
        drive = plant.drive(5)
        assert wait_until(lambda: drive.nmt_state == 5)
        for _ in range(3):
            net.send_message(cobid.COB_SYNC, b"")
            time.sleep(0.02)
        assert wait_until(lambda: len(cap.ids(0x185)) >= 3 and len(cap.ids(0x285)) >= 3)
        tpdos = drive._pdo_config().tpdos
        assert tpdos[0].codec is not None and tpdos[1].codec is not None  # the fast path is in use
        with drive.lock:  # the plant's ticker moves the wheel: compare both paths at one instant
            drive.set_wheel(-1.7, -12.3)
            for tpdo in tpdos[:2]:
                assert drive._tpdo_data(tpdo) == _slow_path(drive, tpdo)
            pos, vel = struct.unpack("<ii", drive._tpdo_data(tpdos[1]))
            assert (pos, vel) == (drive._position_inc, drive._velocity_rpm) and pos < 0 and vel < 0
        sw, mode, torque = struct.unpack("<Hbh", cap.ids(0x185)[-1][1])
        assert (sw, mode, torque) == (node.sdo[eo.STATUSWORD].raw, node.sdo[eo.MODES_DISPLAY].raw,
                                      node.sdo[eo.TORQUE_ACTUAL].raw)
        assert torque == -437
    finally:
        plant.stop()
        net.disconnect()
