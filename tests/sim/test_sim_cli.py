"""`crawlerbench plant`: serves a master from its own loop, prints its status, one-line errors with exit codes."""

from __future__ import annotations

import threading
import time

import pytest
from sim_helpers import master_network, remote, unique_channel, wait_until

from crawlerbench.protocol import objects as eo
from crawlerbench.sim.epos4_od import SIM_MARKER_TEXT


@pytest.mark.timeout(30)
def test_plant_command_serves_a_master_and_reports_status(cli, profile):
    ch = unique_channel()
    net = master_network(ch)
    result: dict[str, object] = {}

    def run() -> None:
        result["out"] = cli("plant", "-i", "virtual", "-c", ch, "--setup", "2wd", "--scenario", "s1",
                            "--fast", "--seed", "4", "--duration", "1.5", "--fault", "drop-node:node=7,at=0")

    thread = threading.Thread(target=run)
    thread.start()
    try:
        node5 = remote(net, profile, 5)
        node7 = remote(net, profile, 7)
        node7.sdo.RESPONSE_TIMEOUT = 0.1
        assert wait_until(lambda: _answers(node5), timeout_s=5.0)
        assert node5.sdo[eo.SIM_MARKER].raw == SIM_MARKER_TEXT
        assert not _answers(node7), "node 7 was dropped by --fault"
    finally:
        thread.join(timeout=10)
        net.disconnect()
    code, out, err = result["out"]  # type: ignore[misc]
    assert code == 0, err
    assert "setup 2wd, scenario s1, lock-step" in out
    assert "fault: drop-node 7 @0s" in out
    assert "7:SOD(silent)" in out.splitlines()[-1]


def _answers(node) -> bool:
    try:
        _ = node.sdo[eo.DEVICE_TYPE].raw
        return True
    except Exception:
        return False


@pytest.mark.timeout(30)
def test_plant_refuses_to_impersonate_nodes_already_on_the_bus(cli):
    ch = unique_channel()
    first: dict[str, object] = {}
    thread = threading.Thread(target=lambda: first.update(out=cli("plant", "-i", "virtual", "-c", ch,
                                                                   "--duration", "2")))
    thread.start()
    time.sleep(0.8)
    code, _, err = cli("plant", "-i", "virtual", "-c", ch, "--duration", "0.5")
    thread.join(timeout=10)
    assert code == 1
    assert "already answer" in err and len(err.strip().splitlines()) == 1
    assert first["out"][0] == 0  # type: ignore[index]


@pytest.mark.timeout(20)
@pytest.mark.parametrize(
    ("args", "code", "needle"),
    [
        (["-i", "socketcan", "-c", "vcan0"], 3, "cannot open CAN bus"),
        (["-i", "virtual", "-c", "x", "--setup", "4wd"], 2, "--setup"),
        (["-i", "virtual", "-c", "x", "--fault", "explode"], 2, "--fault 'explode'"),
        (["-i", "virtual", "-c", "x", "--fault", "drop-node:at=1"], 2, "node"),
        (["-i", "virtual", "-c", "x", "--fault", "emcy:node=9"], 2, "expected one of [5, 6, 7, 120]"),
        (["-i", "virtual", "-c", "x", "--scenario", "nope"], 2, "no such scenario"),
        (["-i", "virtual", "-c", "x", "--duration", "0"], 2, "--duration"),
    ],
)
def test_plant_user_errors_are_one_line_with_exit_codes(cli, args, code, needle):
    got, _, err = cli("plant", *args, "--duration", "0.2") if "--duration" not in args else cli("plant", *args)
    assert got == code
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
