"""summary.json (DESIGN §5): the verdict and numbers of a run, computed against truth."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from hil_bench.io.frame import COMMAND_FRAMES, SENSOR_FRAMES
from hil_bench.monitor.checks import evaluate_checks
from hil_bench.monitor.metrics import mid_stop_window, rmse, stop_metrics, window_mean
from hil_bench.security.report import unauthenticated_summary

#: Estimation errors are taken after this warm-up (the time-stamping window and the
#: compensation's adaptation need a few revolutions; the observers need excitation).
SPEED_WARMUP_S = 0.5
#: XBS errors are taken while braking is active, from this long after the brake onset.
XBS_WARMUP_S = 0.1
#: summary.json ``verdict_note`` of a scenario with ``checks: {}`` (it passes vacuously).
VACUOUS_VERDICT = "no checks: verdict vacuous"


@dataclass(frozen=True)
class RunContext:
    """What the summary needs to know of the scenario and the run besides the trace."""

    scenario: str
    transport: str
    mode: str
    onset_s: float
    stop_speed_mps: float
    radius_m: float
    ideal_distance_m: float | None
    checks: Mapping[str, float]
    braking: bool = True  #: False for runs with no brake (speed-profile drum)
    timing: Mapping[str, Any] = field(default_factory=dict)
    transport_stats: Mapping[str, Any] = field(default_factory=dict)
    faults: Sequence[Mapping[str, Any]] = ()
    security: Mapping[str, Any] | None = None  #: the plant's SecOC report (docs/security.md)


def _null_timing() -> dict[str, Any]:
    null_p = {"p50": None, "p99": None, "max": None}
    return {
        "realtime_factor": None,
        "event_latency_ms": dict(null_p),
        "loop_lateness_ms": dict(null_p),
        "deadline_misses": None,
    }


#: The control path's frames (plant -> ECU sensor frames and period markers, ECU -> plant
#: commands): what ``transport``'s top-level counts count, on every link alike.
CONTROL_FRAMES = SENSOR_FRAMES + COMMAND_FRAMES
#: The nodes of ``transport.by_node`` (a node without a link of its own: null).
NODES = ("plant", "ecu", "monitor")


def node_accounting(link: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """One receiving node's view (``transport.by_node.<node>``), from its link's counters.

    ``expected`` = ``received`` + ``lost``: the frames the alive counters say were sent to this
    node (per frame type in ``by_frame``); ``corrupt`` and ``duplicates`` were dropped (a
    corrupt frame's gap shows in ``lost`` when the next good one arrives); ``reordered``
    arrived late and were delivered. ``sent`` / ``sent_by_frame``: what the node itself sent.
    """
    if not link:
        return None
    got = link.get("received_by_frame") or {}
    lost = link.get("lost_by_frame") or {}
    by_frame = {
        name: {
            "expected": got.get(name, 0) + lost.get(name, 0),
            "received": got.get(name, 0),
            "lost": lost.get(name, 0),
        }
        for name in sorted(set(got) | set(lost))
    }
    out = {k: int(link.get(k) or 0) for k in ("sent", "received", "lost")}
    out["expected"] = out["received"] + out["lost"]
    for k in ("corrupt", "duplicates", "reordered"):
        out[k] = int(link.get(k) or 0)
    out["by_frame"] = by_frame
    out["sent_by_frame"] = dict(link.get("sent_by_frame") or {})
    return out


def transport_counts(links: Mapping[str, Mapping[str, Any] | None]) -> dict[str, Any]:
    """``summary.json.transport``'s counts from each node's link counters (``links``: node ->
    ``LinkStats.as_dict()`` over the stop, or None).

    The top-level counts mean the same on every link (inproc, Zenoh, CAN): the **control
    path** — ``sent``: sensor frames, period markers and commands handed to the plant's and the
    ECU's links; ``received`` / ``lost``: those accepted / found missing by their one receiver
    (the ECU for sensor frames, the plant for commands), so no frame counts twice;
    ``corrupt``, ``duplicates``, ``reordered``: what the plant's and the ECU's links rejected or
    reordered (heartbeats included; the link faults never touch them). ``bus_load``: the
    busiest link's. Heartbeats and the observation streams (truth, estimates) are in
    ``by_node`` (:func:`node_accounting`), each receiving node on its own.
    """
    control = [links[n] for n in ("plant", "ecu") if links.get(n)]

    def total(key: str) -> int:
        return sum(int((link.get(key) or {}).get(f, 0)) for link in control for f in CONTROL_FRAMES)

    out: dict[str, Any] = {
        "sent": total("sent_by_frame"),
        "received": total("received_by_frame"),
        "lost": total("lost_by_frame"),
    }
    for k in ("corrupt", "duplicates", "reordered"):
        out[k] = sum(int(link.get(k) or 0) for link in control)
    loads = [x["bus_load"] for x in control if x.get("bus_load") is not None]
    out["bus_load"] = max(loads) if loads else None
    out["by_node"] = {n: node_accounting(links.get(n)) for n in NODES}
    return out


def _null_transport() -> dict[str, Any]:
    keys = ("sent", "received", "lost", "corrupt", "duplicates", "bus_load")
    return dict.fromkeys(keys)


def build_summary(
    ctx: RunContext,
    cols: Mapping[str, np.ndarray],
    mu_peak: np.ndarray,
    xbs_extra: Mapping[str, np.ndarray],
    theta_true: tuple[float, float] | None,
    theta_true_at: Callable[[float], tuple[float, float]] | None = None,
) -> dict[str, Any]:
    """Assemble summary.json; ``xbs_extra`` holds further XBS estimate columns by observer name.

    DESIGN §5 lists ``transport`` twice: as the link's name and as the frame counts. Both live in
    one object, ``transport: {kind, sent, received, lost, corrupt, duplicates, bus_load}``.
    """
    t = cols["truth.t_s"]
    vx = cols["truth.vx_mps"]
    omega_true = cols["truth.omega_radps"]
    if ctx.braking:
        stop = asdict(
            stop_metrics(
                t,
                vx,
                ctx.radius_m * omega_true,
                cols["truth.mu"],
                mu_peak,
                cols["truth.distance_m"],
                onset_s=ctx.onset_s,
                stop_speed_mps=ctx.stop_speed_mps,
                ideal_distance_m=ctx.ideal_distance_m,
            )
        )
        stopped = stop.pop("stopped")
    else:
        stop = dict.fromkeys(
            ("distance_m", "ideal_distance_m", "efficiency", "friction_utilisation", "duration_s")
        ) | {"wheel_lock_s": None}
        stopped = None

    speed_mask = t >= SPEED_WARMUP_S
    alpha_true = cols["truth.alpha_radps2"]
    xbs_mask = (t >= ctx.onset_s + XBS_WARMUP_S) & (vx >= ctx.stop_speed_mps)
    xbs_true = cols["truth.xbs"]
    xbs_rmse = {
        "switched_adaptive": rmse(cols["ecu.xbs_switched_adaptive"], xbs_true, xbs_mask),
        "augmented_state": rmse(cols["ecu.xbs_augmented_state"], xbs_true, xbs_mask),
    } | {name: rmse(col, xbs_true, xbs_mask) for name, col in xbs_extra.items()}
    if not ctx.braking:
        xbs_rmse = dict.fromkeys(xbs_rmse)
    theta_final = None
    if len(t):
        theta_final = [float(cols["ecu.theta_c"][-1]), float(cols["ecu.theta_d"][-1])]
    estimation = {
        "omega_rmse_raw": rmse(cols["ecu.omega_raw_radps"], omega_true, speed_mask),
        "omega_rmse": rmse(cols["ecu.omega_radps"], omega_true, speed_mask),
        "alpha_rmse_raw": rmse(cols["ecu.alpha_raw_radps2"], alpha_true, speed_mask),
        "alpha_rmse": rmse(cols["ecu.alpha_radps2"], alpha_true, speed_mask),
        "xbs_rmse": xbs_rmse,
        "theta_final": theta_final,
        "theta_true": list(theta_true) if theta_true is not None else None,
        **_theta_mid_stop(ctx, cols, theta_true_at),
        "warmup_s": {"speed": SPEED_WARMUP_S, "xbs_after_onset": XBS_WARMUP_S},
    }
    summary: dict[str, Any] = {
        "scenario": ctx.scenario,
        "mode": ctx.mode,
        "passed": None,
        "stop": stop | {"stopped": stopped},
        "estimation": estimation,
        "timing": _null_timing() | dict(ctx.timing),
        "transport": {"kind": ctx.transport} | _null_transport() | dict(ctx.transport_stats),
        "faults": [dict(f) for f in ctx.faults],
        "security": dict(ctx.security) if ctx.security else unauthenticated_summary(),
        "checks": [],
        "steps": len(t),
    }
    summary["checks"] = evaluate_checks(ctx.checks, summary)
    summary["passed"] = all(c["passed"] for c in summary["checks"])
    if not summary["checks"]:
        summary["verdict_note"] = VACUOUS_VERDICT  # passed, but nothing was checked
    return summary


def _theta_mid_stop(
    ctx: RunContext,
    cols: Mapping[str, np.ndarray],
    theta_true_at: Callable[[float], tuple[float, float]] | None,
) -> dict[str, Any]:
    """θ̂ of the switched adaptive observer averaged over the middle half of the braking window
    (:func:`~hil_bench.monitor.metrics.mid_stop_window`), beside θ_true averaged the same way:
    ``theta_mid_stop``, ``theta_true_mid_stop`` ([c, d], plant convention) and
    ``theta_mid_stop_window_s`` ([from, to]); null where the run does not brake."""
    out: dict[str, Any] = dict.fromkeys(
        ("theta_mid_stop", "theta_true_mid_stop", "theta_mid_stop_window_s")
    )
    t = cols["truth.t_s"]
    window = None
    if ctx.braking and len(t):
        window = mid_stop_window(
            t, cols["truth.vx_mps"], onset_s=ctx.onset_s, stop_speed_mps=ctx.stop_speed_mps
        )
    if window is None:
        return out
    out["theta_mid_stop_window_s"] = list(window)
    out["theta_mid_stop"] = [window_mean(t, cols[f"ecu.theta_{k}"], window) for k in "cd"]
    if theta_true_at is not None:
        true = np.array([theta_true_at(float(x)) for x in t]).reshape(-1, 2)
        out["theta_true_mid_stop"] = [window_mean(t, true[:, k], window) for k in (0, 1)]
    return out
