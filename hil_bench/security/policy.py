"""Whether a run authenticates its commands: ``security.authenticate``, resolved.

``true`` / ``false`` as given; ``null`` (the default) means *on unless the link stays on this
host* — Zenoh with every endpoint on a loopback address, CAN over ``udp_multicast`` with
``hop_limit`` 0 (TTL 0: nothing leaves the host, DESIGN §8), python-can's ``virtual`` bus or a
``vcan`` interface. Across hosts (a router elsewhere, a real CAN interface) anyone on the
network could send a brake command, so that is where the default turns authentication on; on
one host the boundary is the host (docs/security.md), and the summary says
``commands_authenticated: false``. Inproc runs are loopback runs.
"""

from __future__ import annotations

import ipaddress
import re
from typing import Any

_HOST = re.compile(r"^[a-z0-9]+/(?:\[(?P<v6>[^\]]+)\]|(?P<host>[^:/]+))(?::\d+)?", re.IGNORECASE)


def is_loopback_endpoint(endpoint: str) -> bool:
    """Whether a Zenoh endpoint (``tcp/127.0.0.1:7447``, ``tls/[::1]:7447``) is on this host."""
    m = _HOST.match(endpoint)
    if m is None:
        return False
    host = m.group("v6") or m.group("host")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: resolved elsewhere, assume it is another host


def is_loopback_link(transport: Any) -> bool:
    """Whether the scenario's link stays on this host (the default of ``authenticate``)."""
    if transport.kind == "inproc":
        return True
    if transport.kind == "zenoh":
        z = transport.zenoh
        return all(is_loopback_endpoint(e) for e in (*z.listen, *z.connect))
    c = transport.can
    if c.interface == "udp_multicast":
        return c.hop_limit == 0
    return c.interface == "virtual" or str(c.channel).startswith("vcan")


def authenticates(scenario: Any) -> bool:
    """``security.authenticate`` of the scenario, ``null`` resolved (see the module)."""
    value = scenario.security.authenticate
    return (not is_loopback_link(scenario.transport)) if value is None else bool(value)
