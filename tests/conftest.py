"""Shared fixtures, and the network-namespace guard of the whole suite (DESIGN §8).

Tests marked ``multicast`` join a multicast group (python-can's udp_multicast): they run only
inside a fresh network namespace (``scripts/isolated``, as ``make test`` does), where the group
joins cannot leave the host; outside one they are skipped, never run on the host network. The
terminal summary says which case this run was, so skipped network tests do not vanish silently.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"
IN_NETNS = os.environ.get("HIL_BENCH_NETNS") == "1"
NO_NETNS_REASON = "multicast: only inside a fresh network namespace (make test / scripts/isolated)"


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return SCENARIOS


def _threads() -> set[threading.Thread]:
    return {t for t in threading.enumerate() if not isinstance(t, threading._DummyThread)}


@pytest.fixture
def nothing_left_open():
    """Fail a test that leaves a link (bus, session) or a Python thread behind; the link and
    security folders use it for every test (their conftest.py)."""
    from hil_bench.io.link import open_links

    before = _threads()
    yield
    leaked = open_links()
    for link in leaked:
        link.close()
    assert not leaked, f"links left open: {leaked}"
    deadline = time.monotonic() + 2.0
    while (extra := _threads() - before) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not extra, f"threads left running: {extra}"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if IN_NETNS:
        return
    skip = pytest.mark.skip(reason=NO_NETNS_REASON)
    for item in items:
        if item.get_closest_marker("multicast") is not None:
            item.add_marker(skip)


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    skipped = [
        r
        for r in terminalreporter.stats.get("skipped", [])
        if isinstance(r.longrepr, tuple) and NO_NETNS_REASON in str(r.longrepr[2])
    ]
    if IN_NETNS:
        line = "network: inside a fresh network namespace; every network test ran on its loopback"
    else:
        line = (
            f"network: NO network namespace (not run through scripts/isolated): {len(skipped)} "
            "multicast tests SKIPPED; Zenoh tests ran on the host's loopback"
        )
    terminalreporter.write_sep("-", line)
