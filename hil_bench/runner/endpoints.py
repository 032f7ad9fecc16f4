"""Whether another bench already uses a scenario's endpoints: checked before any node starts.

``run`` and ``soak`` use the scenario's endpoints (documented defaults, docs/links.md
"Endpoints") unless ``--isolate`` moves them to free ports. Two benches on the same endpoints
would mix their frames — an ECU answering the other plant, a monitor scoring both — so a start
on endpoints in use is refused with exit 2 and a message naming them:

- Zenoh peer mode: the plant's ``transport.zenoh.listen`` endpoint is already bound;
- Zenoh client mode (through a router) and CAN: another bench's heartbeats or period markers
  or per-period frames are seen within :data:`~hil_bench.io.ports.PROBE_S` of listening.

The plant process checks again at its own start-up (:func:`check_no_other_plant`), for
``hil-bench plant`` started by hand beside a running bench.
"""

from __future__ import annotations

from hil_bench.errors import InputError
from hil_bench.io.ports import PLANT_FRAMES, PROBE_S, bench_frames_seen, bound_endpoint
from hil_bench.runner.link_setup import link_config
from hil_bench.scenario.schema import Scenario

#: What a refused start tells the user to do.
REMEDY = "stop the other bench, configure other endpoints (transport.*), or run with --isolate"


class EndpointInUseError(InputError):
    """Another bench holds this run's endpoints (exit 2, nothing started)."""


def _where(scenario: Scenario) -> str:
    t = scenario.transport
    if t.kind == "zenoh":
        return f"key prefix {t.zenoh.key_prefix} through {', '.join(t.zenoh.connect)}"
    c = t.can
    return f"{c.interface} {c.channel}" + (f":{c.port}" if c.interface == "udp_multicast" else "")


def check_endpoints_free(
    scenario: Scenario, frames: tuple[str, ...] | None = None, source: str = ""
) -> None:
    """Raise :class:`EndpointInUseError` when another bench uses ``scenario``'s endpoints.

    ``frames``: the frames that betray another bench (default: every node's heartbeat and the
    period marker — right before any node of this bench has started).
    """
    transport = scenario.transport
    source = source or str(scenario.source_path or scenario.name)
    if transport.kind == "inproc":
        return
    if transport.kind == "zenoh" and transport.zenoh.mode != "client":
        taken = bound_endpoint(transport.zenoh.listen)
        if taken is not None:
            raise EndpointInUseError(
                source,
                "transport.zenoh.listen",
                f"an endpoint no other process listens on ({REMEDY})",
                f"{taken} already bound: another bench (or a Zenoh router) is running there",
            )
        return
    kwargs = {} if frames is None else {"frames": frames}
    seen = bench_frames_seen(transport.kind, link_config(scenario, "monitor"), **kwargs)
    if seen is not None:
        raise EndpointInUseError(
            source,
            f"transport.{transport.kind}",
            f"endpoints no other bench uses ({REMEDY})",
            f"another bench's {seen} on {_where(scenario)} within {PROBE_S} s of start-up",
        )


def check_no_other_plant(scenario: Scenario) -> None:
    """The plant's own start-up check: its Zenoh listen endpoint free, or no other plant's
    heartbeat, pressure sample or period marker on the bus (this bench's ECU and monitor may
    already be up)."""
    check_endpoints_free(scenario, frames=PLANT_FRAMES)
