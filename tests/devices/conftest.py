"""Fixtures for the device-layer tests: a unique virtual channel, fake drives on it, a bench.

``profile`` comes from tests/conftest.py (the built-in lab-crawler).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from devices_peer import PeerSet, unique_channel

from crawlerbench.bus import BusSettings
from crawlerbench.config.profile import Profile
from crawlerbench.devices.bench import Bench

RATE_HZ = 100.0  # 10 ms cycles keep the integration tests short


@pytest.fixture
def channel() -> str:
    return unique_channel()


@pytest.fixture
def make_peers(channel: str, profile: Profile) -> Iterator[Callable[..., PeerSet]]:
    made: list[PeerSet] = []

    def make(node_ids: tuple[int, ...] = (5, 6, 7), imu: bool = True, **overrides: int) -> PeerSet:
        p = PeerSet(channel, node_ids, imu=profile.can.imu if imu else None, **overrides)
        made.append(p)
        return p

    yield make
    for p in made:
        p.close()


@pytest.fixture
def make_bench(channel: str, profile: Profile) -> Iterator[Callable[..., Bench]]:
    made: list[Bench] = []

    def make(setup: str = "3wd", trace_path: Path | None = None, **kwargs: object) -> Bench:
        kwargs.setdefault("rate_hz", RATE_HZ)
        b = Bench.open(BusSettings("virtual", channel, None), profile, setup, trace_path=trace_path, **kwargs)
        made.append(b)
        return b

    yield make
    for b in made:
        b.__exit__(None, None, None)
