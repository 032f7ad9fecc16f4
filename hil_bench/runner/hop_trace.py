"""Where a lockstep period's wall time goes: the instants of each hop, per period, per node.

A lockstep period is one sequential round trip, so its wall time is the sum of its hops::

    plant step → plant send → ECU receive (transport) → ECU main thread → ECU step
    → command send → plant receive (transport) → plant main thread → next plant step

Each node stamps the instants it sees (``time.monotonic_ns``; CLOCK_MONOTONIC is one clock for
every process of a host) into a :class:`HopTrace` and leaves it in the run folder at the end
of the stop (``<node>_hops.npz``); :func:`hop_table` joins the two nodes' traces by period and
gives each hop's p50 / p99 in µs (``hil-bench bench closed-loop``). Stamping is a dict store
(≈ 0.1 µs); the monitor is on none of these hops.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The instants of one period, in the order they happen (node: what it is).
POINTS: tuple[tuple[str, str, str], ...] = (
    ("plant", "step", "plant: period starts (plant step)"),
    ("plant", "send", "plant: sensor frame handed to the link"),
    ("plant", "sent", "plant: link send returned"),
    ("ecu", "marker_rx", "ECU: period marker received by the transport"),
    ("ecu", "marker_taken", "ECU: marker taken by the main thread"),
    ("ecu", "compute", "ECU: step starts"),
    ("ecu", "computed", "ECU: step done, command handed to the link"),
    ("ecu", "answered", "ECU: link send returned"),
    ("plant", "command_rx", "plant: command received by the transport"),
    ("plant", "command_taken", "plant: command taken by the main thread"),
)
#: The hops between consecutive points (the last one closes the period at the next step).
HOPS: tuple[str, ...] = (
    "plant step",
    "plant send",
    "wire plant→ECU (to the transport's receive)",
    "ECU hand-off to its main thread",
    "ECU inbox (marker → step)",
    "ECU step",
    "ECU send",
    "wire ECU→plant (to the transport's receive)",
    "plant hand-off to its main thread",
    "plant: command → next period",
)


class HopTrace:
    """One node's instants of each period (``points[name][step] = monotonic ns``)."""

    def __init__(self, node: str) -> None:
        self.node = node
        self.points: dict[str, dict[int, int]] = {
            name: {} for owner, name, _ in POINTS if owner == node
        }

    def save(self, run_dir: Path) -> None:
        arrays = {
            name: np.array(sorted(stamps.items()), dtype=np.int64).reshape(-1, 2)
            for name, stamps in self.points.items()
        }
        np.savez(trace_path(run_dir, self.node), **arrays)  # type: ignore[arg-type]


def trace_path(run_dir: Path, node: str) -> Path:
    return run_dir / f"{node}_hops.npz"


def hop_table(run_dir: Path) -> list[dict[str, float | str | int]] | None:
    """Each hop's p50 / p99 / mean in µs over the periods both traces cover (None: no traces).

    A period counts when all its points and the next period's start are stamped (a period
    without its command, or the last one, is left out).
    """
    stamps: dict[str, dict[int, int]] = {}
    for node in ("plant", "ecu"):
        path = trace_path(run_dir, node)
        if not path.exists():
            return None
        with np.load(path) as data:
            for name in data.files:
                stamps[name] = {int(s): int(t) for s, t in data[name]}
    names = [name for _, name, _ in POINTS]
    steps = sorted(
        k for k in stamps["step"] if all(k in stamps[n] for n in names) and k + 1 in stamps["step"]
    )
    if not steps:
        return None
    instants = np.array([[stamps[n][k] for n in names] + [stamps["step"][k + 1]] for k in steps])
    hops_us = np.diff(instants, axis=1) * 1e-3
    period_us = (instants[:, -1] - instants[:, 0]) * 1e-3
    rows: list[dict[str, float | str | int]] = []
    for i, hop in enumerate(HOPS):
        col = hops_us[:, i]
        rows.append(
            {
                "hop": hop,
                "p50_us": float(np.percentile(col, 50)),
                "p99_us": float(np.percentile(col, 99)),
                "mean_us": float(col.mean()),
            }
        )
    rows.append(
        {
            "hop": "period",
            "p50_us": float(np.percentile(period_us, 50)),
            "p99_us": float(np.percentile(period_us, 99)),
            "mean_us": float(period_us.mean()),
            "periods": len(steps),
        }
    )
    return rows
