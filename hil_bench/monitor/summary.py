"""summary.json (DESIGN §5): the verdict and numbers of a run, computed against truth."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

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
