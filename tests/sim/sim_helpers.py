"""Helpers for the simulator tests: unique virtual channels, a stand-in physics, a master network."""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable

import can
import canopen
import numpy as np

from crawlerbench.config import Profile, Scenario
from crawlerbench.config.scenario import Fault
from crawlerbench.sim.epos4_od import build_object_dictionary
from crawlerbench.sim.plant import SimulatedPlant


def unique_channel(prefix: str = "cb-sim") -> str:
    return f"{prefix}-{uuid.uuid4().hex[:10]}"


class StandInPhysics:
    """A trivial rigid crawler for wire tests: the wheels roll without slip, torque accelerates it."""

    def __init__(self, theta0_rad: float = -1.1, rate_noise_std: float = 0.0, seed: int = 0, damping: float = 0.5):
        self.damping = damping
        self.theta_rad = theta0_rad
        self.theta_dot_rad_s = 0.0
        self.omega_rad_s = np.zeros(3)
        self.wheel_angle_rad = np.zeros(3)
        self.steps: list[tuple[float, float, tuple[float, ...]]] = []
        self._rng = np.random.default_rng(seed)
        self._std = rate_noise_std

    def step(self, torque_nm: np.ndarray, dt_s: float, scenario_t_s: float) -> None:
        self.steps.append((dt_s, scenario_t_s, tuple(float(x) for x in torque_nm)))
        acc = 0.01 * float(np.sum(torque_nm)) - self.damping * self.theta_dot_rad_s
        self.theta_dot_rad_s += acc * dt_s
        self.theta_rad += self.theta_dot_rad_s * dt_s
        self.omega_rad_s = np.full(3, self.theta_dot_rad_s * 0.54 / 0.04)
        self.wheel_angle_rad = self.wheel_angle_rad + self.omega_rad_s * dt_s

    def imu_rate(self, t_s: float) -> float:
        return self.theta_dot_rad_s + (self._rng.normal(0.0, self._std) if self._std else 0.0)


def make_plant(
    profile: Profile, scenario: Scenario, channel: str, *, setup: str = "3wd", fast: bool = False,
    faults: list[Fault] | None = None, physics: object | None = None, **kwargs: object,
) -> SimulatedPlant:
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    return SimulatedPlant(profile, setup, scenario, bus, fast=fast, faults=faults,
                          physics=physics or StandInPhysics(), **kwargs)  # type: ignore[arg-type]


def master_network(channel: str) -> canopen.Network:
    net = canopen.Network()
    net.NOTIFIER_CYCLE = 0.1  # quick shutdown in tests
    net.connect(interface="virtual", channel=channel, receive_own_messages=False)
    return net


def remote(net: canopen.Network, profile: Profile, node_id: int) -> canopen.RemoteNode:
    node = canopen.RemoteNode(node_id, build_object_dictionary(profile, node_id))
    node.sdo.RESPONSE_TIMEOUT = 0.5
    net.add_node(node)
    return node


class Capture(can.Listener):
    """Every frame the master side sees, with a monotonic receive time."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, int, bytes]] = []

    def on_message_received(self, msg: can.Message) -> None:
        self.frames.append((time.monotonic(), msg.arbitration_id, bytes(msg.data)))

    def ids(self, can_id: int) -> list[tuple[float, bytes]]:
        return [(t, d) for t, i, d in list(self.frames) if i == can_id]


def capture(net: canopen.Network) -> Capture:
    cap = Capture()
    assert net.notifier is not None
    net.notifier.add_listener(cap)
    return cap


def wait_until(pred: Callable[[], bool], timeout_s: float = 2.0, step_s: float = 0.005) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step_s)
    return pred()


def run_syncs(net: canopen.Network, plant: SimulatedPlant, n: int, timeout_s: float = 5.0) -> None:
    """Send n SYNCs, each after the plant has processed the previous one (lock-step pacing)."""
    for _ in range(n):
        target = plant.syncs + 1
        net.send_message(0x080, b"")
        assert wait_until(lambda t=target: plant.syncs >= t, timeout_s=timeout_s, step_s=0.0005), "SYNC not processed"


def enable_by_sdo(node: canopen.RemoteNode, torque_permille: int = 0) -> None:
    """Put a drive into OPERATION ENABLED in CST over SDO (no PDOs needed)."""
    node.sdo[0x6060].raw = 10
    node.sdo[0x6071].raw = torque_permille
    for cw in (0x06, 0x07, 0x0F):
        node.sdo[0x6040].raw = cw
