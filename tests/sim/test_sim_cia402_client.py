"""An independent client: canopen's own RemoteNode + BaseNode402 drives a simulated EPOS4 through CiA 402."""

from __future__ import annotations

import time

import canopen
import pytest
from sim_helpers import make_plant, master_network, unique_channel, wait_until

from crawlerbench.protocol import objects as eo
from crawlerbench.sim.cia402 import State
from crawlerbench.sim.epos4_od import build_object_dictionary


@pytest.mark.timeout(30)
def test_base_node_402_reaches_operation_enabled_and_back(profile, nom):
    ch = unique_channel()
    net = master_network(ch)
    plant = make_plant(profile, nom, ch).start()
    try:
        node = canopen.BaseNode402(5, build_object_dictionary(profile, 5))
        node.sdo.RESPONSE_TIMEOUT = 0.5
        net.add_node(node)
        drive = plant.drive(5)
        # trap: setup_402_state_machine asserts on the NMT state learnt from heartbeats
        node.sdo[eo.PRODUCER_HEARTBEAT].raw = 50
        assert wait_until(lambda: node.nmt.state == "PRE-OPERATIONAL")
        node.setup_402_state_machine(read_pdos=True)  # uploads our PDO records over SDO
        assert 0x6041 in node.tpdo_values and 0x6040 in node.rpdo_pointers
        node.nmt.state = "OPERATIONAL"
        net.sync.start(0.01)
        try:
            assert wait_until(lambda: drive.nmt_state == 5)
            node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"  # the setter swallows errors: check the drive itself
            assert drive.mode_display == eo.MODE_CST
            assert node.op_mode == "CYCLIC SYNCHRONOUS TORQUE"
            node.state = "OPERATION ENABLED"
            assert drive.cia.state == State.OPERATION_ENABLED
            assert node.state == "OPERATION ENABLED"
            node.sdo[eo.TARGET_TORQUE].raw = 250
            assert wait_until(lambda: node.tpdo_values.get(eo.TORQUE_ACTUAL) == 250)
            node.state = "SWITCH ON DISABLED"
            assert drive.cia.state == State.SWITCH_ON_DISABLED
            assert drive.applied_torque_permille == 0
            time.sleep(0.05)
            assert node.tpdo_values[eo.TORQUE_ACTUAL] == 0
        finally:
            net.sync.stop()
    finally:
        plant.stop()
        net.disconnect()
