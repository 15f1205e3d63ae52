"""The udp_multicast tier: the simulated plant and the master in separate processes, on python-can's
udp_multicast interface, inside a private network namespace that has only loopback.

scripts/netns-tier makes the namespace (``make test`` runs it); here every test marked ``netns`` is
skipped unless this process really is in such a namespace (its only interface is ``lo``, it is not
the host's namespace, multicast is routed on ``lo``), so no udp_multicast frame can leave the machine.
In the main suite (the host's namespace) they skip with that reason.

One plant per namespace at a time: its sockets on the udp_multicast port see every group joined in the
namespace. The plant process is module-wide; each test starts its own master against it.
"""

from __future__ import annotations

import os
import random
from collections.abc import Iterator

import pytest
from netns_helpers import REQUIRE_ENV, Plant, netns_problem, start_plant, stop_plant, warm_up


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    marked = [item for item in items if item.get_closest_marker("netns")]
    if not marked:
        return
    problem = netns_problem()
    if problem is None:
        return
    if os.environ.get(REQUIRE_ENV) == "1":
        raise pytest.UsageError(f"{REQUIRE_ENV}=1 but: {problem}")
    skip = pytest.mark.skip(reason=f"netns tier: {problem}")
    for item in marked:
        item.add_marker(skip)


@pytest.fixture(scope="module")
def group() -> str:
    """A multicast group of the administratively scoped range, one per module."""
    return f"239.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(1, 254)}"


@pytest.fixture(scope="module")
def plant(group: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Plant]:
    """The module's plant: lock-step (each SYNC advances it one period), so timing never matters."""
    folder = tmp_path_factory.mktemp("plant")
    p = start_plant(group, folder, "--fast")
    try:
        warm_up(p, group, folder)
        yield p
    finally:
        stop_plant(p)


