"""Fixtures of the link tests: nothing left open, free ports, the network-namespace guard."""

from __future__ import annotations

import pytest

from hil_bench.io.ports import free_port


@pytest.fixture(autouse=True)
def _nothing_left_open(nothing_left_open):
    """Every test here: no link or thread left behind (tests/conftest.py)."""
    yield


@pytest.fixture
def udp_ports() -> dict[str, int]:
    """Free ports for the main and the monitor bus of a udp_multicast link."""
    port = free_port("udp")
    monitor_port = free_port("udp")
    while monitor_port == port:
        monitor_port = free_port("udp")
    return {"port": port, "monitor_port": monitor_port}


@pytest.fixture
def tcp_port() -> int:
    return free_port("tcp")
