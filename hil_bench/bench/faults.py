"""The fault table of issues 6 and 14: one ABS stop per fault kind and road, against the same
stop without faults.

Each road's shipped stop (:data:`ROADS`: ``scenarios/abs_<road>.yaml``, five-phase ABS on the
ECU's estimates) runs once without faults, then once per fault kind of DESIGN §7 with one
representative parameter set (:data:`FAULTS`), every window starting at 1.0 s, mid-stop. The
roads are the shipped ones and both shipped μ-jumps (dry to wet and wet to dry at 1.2 s,
inside the fault windows). Each run goes in every mode of ``modes`` (:data:`MODES`): ``fast``
(one process, the default: short) and lockstep over Zenoh and CAN (three processes, about
1.3× real time: ``--modes fast,zenoh,can``, inside ``scripts/isolated``). The lockstep runs
give the same truth, estimates and edges as fast mode wherever the link delivers what fast
mode does (DESIGN §1), so their rows show what the link adds: link faults on a real link,
and whether the run finished with a summary at all. ``process_restart`` needs the
supervisor: the soak (``hil-bench soak``) covers it. A kind the ECU cannot detect from what
it receives is listed with the reason (:data:`NOT_OBSERVABLE`); a kind not detected without
such a reason is a detection gap.

Per fault: detected or not and the time to detect (``summary.json.faults``: detected_s −
start_s), the first injected symptom for encoder faults (the first edge that differs from the
no-fault run), the flags raised, the ECU's response, stopping efficiency, XBS error (switched
adaptive, estimated), wheel-lock time, and the re-convergence time after the fault ends.

The ECU's response is read from the run itself: the diagnostics' degradation of every step
(recorded by :class:`DegradationTap` around the ECU's own diagnostics: observer freeze and
reset), the wheel-speed estimator's re-locks and lock losses (its counters), the observers'
numerical restarts, and the ABS fallback (``abs_phase`` 9 in ecu.csv). In lockstep the ECU
runs in its own process: only the fallback is read (from ecu.csv), the rest shows as "n/a".

Re-convergence (``reconverge_s``, per estimate ``reconverge_{omega,alpha,xbs}_s``): the time
after ``end_s`` until the errors of the ECU's compensated ω̂ and α̂ (ω̂ − ω, α̂ − α) and of
its switched adaptive XBS are all back inside the no-fault run's band — within
:data:`RECONVERGE_FACTOR` × their no-fault level — and stay there for :data:`DWELL_S`, each
error taken as an RMS over a trailing :data:`WINDOW_S` window; the no-fault level is the
no-fault run's RMS error over the stop (ω̂ and α̂ after the speed warm-up, XBS from the XBS
warm-up after the onset, all until the stop speed); ``reconverge_s`` is the latest of the
three (None: one of them not back before the stop ended). A step without ECU output
(nothing arrived) counts as not converged. In fast mode the series are those of ecu.csv and
truth.csv, taken from the monitor's trace, which also holds the steps without ECU output that
truth.csv leaves out; in lockstep they are read from the run folder's CSV files.

    hil-bench bench faults                     # prints the table and the goals
    scripts/isolated hil-bench bench faults --modes fast,zenoh,can   # also in lockstep
    python -m hil_bench.bench.faults --out DIR # also keeps every run folder in DIR

    python -m hil_bench.bench.faults --roads dry_asphalt --kinds edge_jitter,sensor_drift

References: issues 6 and 14 (evidence and goals); DESIGN §7; docs/faults.md (detection,
degradation).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from hil_bench.ecu.diagnostics import Diagnosis, EcuDiagnostics
from hil_bench.faults.flags import FaultFlag
from hil_bench.monitor.metrics import LOCK_SPEED_RATIO
from hil_bench.monitor.monitor import Monitor
from hil_bench.monitor.summary import SPEED_WARMUP_S, XBS_WARMUP_S
from hil_bench.runner.assemble import Assembly, monitor_setup
from hil_bench.runner.inproc import run_inproc
from hil_bench.runner.run import prepare_run_folder
from hil_bench.scenario.load import load_scenario
from hil_bench.scenario.schema import Scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIO_FILE = REPO / "scenarios" / "abs_dry_asphalt.yaml"
#: the shipped ABS stops by road, and a μ-jump (issue 14: "the shipped roads and a μ-jump")
ROADS: dict[str, Path] = {
    road: REPO / "scenarios" / f"abs_{road}.yaml"
    for road in (
        "dry_asphalt", "wet_asphalt", "dry_cobblestone", "snow", "mu_jump_dry_wet",
        "mu_jump_wet_dry",
    )
}  # fmt: skip
#: mode name -> transport kind (None: one process, fast mode; else lockstep over that link)
MODES: dict[str, str | None] = {"fast": None, "zenoh": "zenoh", "can": "can"}
#: roads with the stricter efficiency goal (issue 14: ≥ 0.85 on the shipped dry and wet roads)
STRICT_ROADS = frozenset(("dry_asphalt", "wet_asphalt"))
#: Why a kind can escape the ECU, from what it receives alone (listed with any row that was
#: not detected; a row not detected without an entry is a detection gap, not a limit).
NOT_OBSERVABLE: dict[str, str] = {
    "sensor_bias": (
        "a pressure offset inside the actuator model's band (2 bar + 5 %) is what a brake-gain "
        "calibration error looks like; a drum-speed offset is seen at its onset by the "
        "wheel-drum momentum balance from about 25–32 mm/s (its allowance, docs/faults.md), "
        "below that, or without the drum's M_eq, it is a slip the wheel could have (the "
        "free-rolling check sees it only with the brake off)"
    ),
    "sensor_drift": (
        "a drum-speed drift slower than the momentum balance's allowance over its window "
        "(≈ 0.6–0.8 m/s² on the tudelft rig, docs/faults.md) looks like slip until it leaves "
        "the overrun bound; a pressure drift inside the actuator model's trend allowance is "
        "what a lag calibration error looks like"
    ),
    "sensor_noise": "noise below the sensor's declared noise level is the sensor's own",
    "sensor_stuck": (
        "a value frozen while the true signal is constant within one LSB is what a healthy "
        "sensor reports too"
    ),
    "edge_jitter": (
        "below 30 rad/s the fourth difference of the edge times is dominated by the wheel's "
        "own deceleration (∝ α³/ω⁷): jitter there is judged only by the worst-case bounds"
    ),
    "frame_delay": (
        "in fast mode and lockstep a delayed frame still arrives in its period: the ECU's "
        "inputs are unchanged, so there is nothing to detect (and nothing to degrade)"
    ),
    "frame_reorder": (
        "in fast mode and lockstep the inbox re-sorts a period's frames by their period index: "
        "what reaches the ECU is in order"
    ),
}

#: One representative parameter set per fault kind (DESIGN §7 but ``process_restart``). Faults
#: that degrade a stream run 0.5 s; faults that cut a signal off entirely (dropouts, a stuck
#: sensor, bus-off) 0.3 s. All start at 1.0 s (≈ 18 m/s, mid-stop).
FAULTS: tuple[dict[str, Any], ...] = (
    {"kind": "missing_edges", "start_s": 1.0, "end_s": 1.5, "probability": 0.05},
    {"kind": "extra_edges", "start_s": 1.0, "end_s": 1.5, "rate_hz": 30.0},
    {"kind": "edge_jitter", "start_s": 1.0, "end_s": 1.5, "std_s": 20e-6},
    {"kind": "encoder_dropout", "start_s": 1.0, "end_s": 1.3},
    {"kind": "broken_tooth", "start_s": 1.0, "end_s": 1.5, "tooth": 17},
    {"kind": "direction_glitch", "start_s": 1.0, "end_s": 1.5, "edges": 2},
    {"kind": "sensor_noise", "start_s": 1.0, "end_s": 1.5, "sensor": "pressure", "std": 2.0},
    {"kind": "sensor_bias", "start_s": 1.0, "end_s": 1.5, "sensor": "drum_speed", "bias": 0.5},
    {
        "kind": "sensor_drift",
        "start_s": 1.0,
        "end_s": 1.5,
        "sensor": "pressure",
        "rate_per_s": 50.0,
    },
    {
        "kind": "sensor_drift",
        "start_s": 1.0,
        "end_s": 1.5,
        "sensor": "drum_speed",
        "rate_per_s": 1.0,
    },
    {"kind": "sensor_stuck", "start_s": 1.0, "end_s": 1.3, "sensor": "pressure"},
    {"kind": "sensor_dropout", "start_s": 1.0, "end_s": 1.3, "sensor": "drum_speed"},
    {"kind": "frame_loss", "start_s": 1.0, "end_s": 1.5, "probability": 0.02},
    {"kind": "frame_burst_loss", "start_s": 1.0, "end_s": 1.5, "burst_frames": 10, "every_s": 0.1},
    {"kind": "frame_delay", "start_s": 1.0, "end_s": 1.5, "delay_s": 0.004, "jitter_s": 0.002},
    {"kind": "frame_duplicate", "start_s": 1.0, "end_s": 1.5, "probability": 0.05},
    {"kind": "frame_reorder", "start_s": 1.0, "end_s": 1.5, "probability": 0.05},
    {"kind": "frame_corrupt", "start_s": 1.0, "end_s": 1.5, "probability": 0.01},
    {"kind": "bus_off", "start_s": 1.0, "end_s": 1.3},
)
#: The no-fault stop from other initial speeds: how the ABS itself behaves near the stop speed
#: when its cycles fall differently (a fault shifts the cycles too).
CONTROLS: tuple[str, ...] = ("rig.drum.initial_speed_mps=23.0", "rig.drum.initial_speed_mps=27.0")
ENCODER_KINDS = frozenset(
    ("missing_edges", "extra_edges", "edge_jitter", "encoder_dropout", "broken_tooth",
     "direction_glitch")
)  # fmt: skip
LINK_KINDS = frozenset(
    ("frame_loss", "frame_burst_loss", "frame_delay", "frame_duplicate", "frame_reorder",
     "frame_corrupt", "bus_off")
)  # fmt: skip

#: the series the bench reads (monitor trace or CSV files)
TRUTH_COLUMNS = ("t_s", "vx_mps", "omega_radps", "alpha_radps2", "xbs", "pressure_bar")
ECU_COLUMNS = ("omega_radps", "alpha_radps2", "xbs_switched_adaptive", "abs_phase", "fault_flags")

WINDOW_S = 0.05  #: moving window of the re-convergence errors
DWELL_S = 0.1  #: ... which must then stay within the band this long (or to the stop's end)
RECONVERGE_FACTOR = 1.5  #: "back to normal": within this factor of the no-fault level
# the goals of issue 14 (issue 6's were 50 ms, 0.75 and 500 ms)
DETECT_GOAL_S = 0.05  #: a broken tooth: one revolution (it shows once a revolution)
EFFICIENCY_GOAL = 0.80
EFFICIENCY_GOAL_STRICT = 0.85  #: on :data:`STRICT_ROADS`
RECONVERGE_GOAL_S = 0.3
_HUGE = 1e150
#: flags listed per fault: from its start to this long after its end (FaultLog's grace)
FLAGS_AFTER_END_S = 0.5


class DegradationTap:
    """The ECU's own diagnostics, with the degradation of every step kept for the bench.

    The ECU's outputs carry the flags but not what the diagnostics asked the ECU to do
    (freeze, reset); this wrapper delegates every call and records ``(t_s, degraded)``.
    """

    def __init__(self, inner: EcuDiagnostics) -> None:
        self.inner = inner
        self.steps: list[tuple[float, bool, bool]] = []  #: (t_s, freeze_observers, reset)

    def reset(self) -> None:
        self.inner.reset()
        self.steps = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)  # everything else the ECU reads: the inner's

    def step(self, t_s: float, *args: Any, **kwargs: Any) -> Diagnosis:
        diagnosis = self.inner.step(t_s, *args, **kwargs)
        d = diagnosis.degraded
        self.steps.append((t_s, d.freeze_observers, d.reset_observers))
        return diagnosis


@dataclass
class Run:
    """One run as the bench reads it: truth of every plant step, the ECU's output aligned to it
    (NaN where the ECU produced nothing for a step), and the ECU's response counters."""

    summary: dict[str, Any]
    t_s: np.ndarray  #: plant time of every step
    truth: dict[str, np.ndarray]
    ecu: dict[str, np.ndarray]
    edges: np.ndarray  #: (n, 2): time and count of each edge after the sensor stage
    #: the ECU's internals, None where they are not observable (lockstep: its own process)
    freeze_s: float | None  #: time the diagnostics held the observers frozen
    resets: int | None  #: observer re-initialisations after a long freeze (diagnostics' pulse)
    restarts: int | None  #: numerical restarts of the switched adaptive observer (it diverged)
    relocks: int | None  #: the wheel-speed estimator's tooth-index corrections
    lock_losses: int | None  #: ... and resets of everything angle-locked
    period_s: float
    onset_s: float
    stop_speed_mps: float
    radius_m: float
    mode: str = "fast"  #: :data:`MODES`


def run_one(scenario: Scenario, out: Path) -> Run:
    """Run ``scenario`` in process (fast mode) into ``out`` the way ``hil-bench run`` does,
    with the ECU's diagnostics tapped.

    The columns come from the monitor's trace, which is what truth.csv and ecu.csv are written
    from; truth.csv holds only the steps that also have an ECU row, the trace every step.
    """
    prepare_run_folder(out, scenario)
    assembly = Assembly.from_scenario(scenario)
    ecu = assembly.ecu
    tap = DegradationTap(ecu.diagnostics)
    ecu.diagnostics = tap  # type: ignore[assignment]  # same surface: reset() and step()
    monitor = Monitor(monitor_setup(scenario), None)
    wall_s = run_inproc(assembly, monitor, None)
    with np.errstate(over="ignore"):  # a diverged observer's RMSE overflows: shown as such
        summary = monitor.finish(out, wall_s)
    period_s = 1.0 / scenario.controller.rate_hz
    trace = monitor.trace
    steps = sorted(trace.truth)
    truth = {
        name: np.array([getattr(trace.truth[k], name) for k in steps], dtype=float)
        for name in TRUTH_COLUMNS
    }
    ecu_cols = {}
    for name in ECU_COLUMNS:
        ecu_cols[name] = np.array(
            [getattr(trace.ecu[k], name) if k in trace.ecu else np.nan for k in steps],
            dtype=float,
        )
    return Run(
        summary=summary,
        t_s=truth["t_s"],
        truth=truth,
        ecu=ecu_cols,
        edges=np.column_stack([trace.edges_t_s, trace.edges_count]).reshape(-1, 2),
        freeze_s=sum(period_s for _, freeze, _ in tap.steps if freeze),
        resets=sum(1 for _, _, reset in tap.steps if reset),
        restarts=ecu.switched_adaptive.restarts,
        relocks=ecu.wheel_speed.relocks,
        lock_losses=ecu.wheel_speed.lock_losses,
        period_s=period_s,
        onset_s=scenario.braking.start_s,
        stop_speed_mps=scenario.braking.stop_speed_mps,
        radius_m=scenario.rig.wheel.radius_m,
    )


def folder(fault: Mapping[str, Any]) -> str:
    """A fault's run folder: its kind, and its sensor for a sensor fault (a kind may come
    with both sensors)."""
    sensor = fault.get("sensor")
    return str(fault["kind"]) if sensor is None else f"{fault['kind']}_{sensor}"


def lockstep_sets(mode: str) -> list[str]:
    """The ``--set`` changes that run a scenario in ``mode`` (:data:`MODES`)."""
    kind = MODES[mode]
    return [] if kind is None else [f"transport.kind={kind}", "transport.mode=lockstep"]


def load_in_mode(file: Path, sets: Sequence[str], mode: str) -> Scenario:
    """``file`` with ``sets``, in ``mode``; a lockstep run on loopback ports of its own (as
    ``hil-bench run --isolate``: one run's sockets never meet the next one's)."""
    sets = [*sets, *lockstep_sets(mode)]
    scenario = load_scenario(file, sets)
    if MODES[mode] is None:
        return scenario
    from hil_bench.io.ports import isolated_overrides

    return load_scenario(file, [*sets, *isolated_overrides(scenario.to_dict()["transport"])])


def _read_csv(path: Path, names: Sequence[str]) -> dict[str, np.ndarray]:
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    cols = {name: header.index(name) for name in names}
    return {
        name: np.array([float(r[i]) if r[i] != "" else np.nan for r in rows], dtype=float)
        for name, i in cols.items()
    }


def run_linked(scenario: Scenario, out: Path) -> Run:
    """Run ``scenario`` (a lockstep transport) in three processes the way ``hil-bench run``
    does; the series from the run folder's truth.csv, ecu.csv and edges.csv.

    truth.csv holds the steps with an ECU row only: a step the ECU did not answer is missing
    here, where fast mode shows it as no output (not converged)."""
    from hil_bench.runner.run import run_scenario

    summary = run_scenario(scenario, out, show_progress=False)
    truth = _read_csv(out / "truth.csv", TRUTH_COLUMNS)
    ecu_rows = _read_csv(out / "ecu.csv", ("t_s", *ECU_COLUMNS))
    period_s = 1.0 / scenario.controller.rate_hz
    steps = np.rint(truth["t_s"] / period_s).astype(np.int64)
    index = {int(k): i for i, k in enumerate(np.rint(ecu_rows["t_s"] / period_s).astype(np.int64))}
    at = np.array([index.get(int(k), -1) for k in steps], dtype=np.int64)
    ecu_cols = {
        name: np.where(at >= 0, ecu_rows[name][np.maximum(at, 0)], np.nan) for name in ECU_COLUMNS
    }
    edges = _read_csv(out / "edges.csv", ("t_s", "count"))
    return Run(
        summary=summary,
        t_s=truth["t_s"],
        truth=truth,
        ecu=ecu_cols,
        edges=np.column_stack([edges["t_s"], edges["count"]]).reshape(-1, 2),
        freeze_s=None,
        resets=None,
        restarts=None,
        relocks=None,
        lock_losses=None,
        period_s=period_s,
        onset_s=scenario.braking.start_s,
        stop_speed_mps=scenario.braking.stop_speed_mps,
        radius_m=scenario.rig.wheel.radius_m,
        mode=scenario.transport.kind,
    )


def run_mode(scenario: Scenario, out: Path, mode: str) -> Run | str:
    """The run in ``mode``; for a lockstep run that ends without a summary (a node died, the
    run hung past the supervisor's limits) the reason instead: that is the row's finding."""
    if MODES[mode] is None:
        return run_one(scenario, out)
    try:
        return run_linked(scenario, out)
    except Exception as exc:  # the failure is the measurement
        return f"{type(exc).__name__}: {exc}".splitlines()[0][:200]


# -- measures ---------------------------------------------------------------------------------


def moving_rms(x: np.ndarray, n: int) -> np.ndarray:
    """RMS of the trailing ``n`` samples ending at each sample (fewer at the start); inf where
    the window holds a NaN (no estimate: not converged). Magnitudes are clipped at 1e150 so
    the squares of a diverged estimate stay finite (and far above any level)."""
    clipped = np.clip(x, -_HUGE, _HUGE)
    padded = np.concatenate([np.zeros(n - 1), clipped])
    count = np.minimum(np.arange(1, len(x) + 1), n)
    windows = sliding_window_view(padded, n)
    out = np.sqrt(np.sum(windows * windows, axis=1) / count)
    missing = sliding_window_view(np.concatenate([np.zeros(n - 1, bool), np.isnan(x)]), n)
    out[missing.any(axis=1)] = math.inf
    return out


def stop_end_s(run: Run) -> float:
    """Time of the first sample below the stop speed after the onset (or the run's end)."""
    below = np.nonzero((run.t_s >= run.onset_s) & (run.truth["vx_mps"] < run.stop_speed_mps))[0]
    return float(run.t_s[below[0]] if below.size else run.t_s[-1])


#: the estimates whose re-convergence the bench measures, in the order of :func:`errors`
ESTIMATES = ("omega", "alpha", "xbs")


def errors(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Errors of the compensated ω̂ (rad/s) and α̂ (rad/s²) and of the switched adaptive XBS at
    every step."""
    e_omega = run.ecu["omega_radps"] - run.truth["omega_radps"]
    e_alpha = run.ecu["alpha_radps2"] - run.truth["alpha_radps2"]
    e_xbs = run.ecu["xbs_switched_adaptive"] - run.truth["xbs"]
    return e_omega, e_alpha, e_xbs


def no_fault_levels(run: Run) -> tuple[float, float, float]:
    """RMS errors of ω̂, α̂ and XBS over the stop (after their warm-ups) of a run."""
    t, end = run.t_s, stop_end_s(run)
    e_omega, e_alpha, e_xbs = errors(run)
    speed = (t >= SPEED_WARMUP_S) & (t < end)
    w, a = e_omega[speed], e_alpha[speed]
    x = e_xbs[(t >= run.onset_s + XBS_WARMUP_S) & (t < end)]
    return tuple(float(np.sqrt(np.nanmean(e * e))) for e in (w, a, x))  # type: ignore[return-value]


def latest(values: Sequence[float | None]) -> float | None:
    """The latest of per-estimate re-convergence times; None if any did not re-converge."""
    return None if any(v is None for v in values) else max(values)  # type: ignore[type-var]


def reconvergence_s(
    t_s: np.ndarray, err: np.ndarray, level: float, end_s: float, until_s: float, n: int
) -> float | None:
    """Time after ``end_s`` until the trailing ``n``-sample RMS of ``err`` is within
    RECONVERGE_FACTOR × ``level`` and stays there for DWELL_S (or until ``until_s``, the end
    of the stop); None if that does not happen before ``until_s``.

    The dwell keeps a chance passage through the band (a reset estimate that happens to lie
    near the truth for a moment) from counting as re-convergence.
    """
    inside = moving_rms(err, n) <= RECONVERGE_FACTOR * level
    for i in np.nonzero((t_s >= end_s - 1e-9) & (t_s < until_s))[0]:
        horizon = (t_s >= t_s[i]) & (t_s <= min(t_s[i] + DWELL_S, until_s))
        if inside[horizon].all():
            return float(t_s[i] - end_s)
    return None


def first_difference_s(edges: np.ndarray, reference: np.ndarray) -> float | None:
    """Time of the first edge event (t, count) that differs from the reference run's."""
    n = min(len(edges), len(reference))
    differs = np.nonzero(np.any(edges[:n] != reference[:n], axis=1))[0]
    if differs.size:
        i = int(differs[0])
        return float(min(edges[i, 0], reference[i, 0]))
    if len(edges) != len(reference):
        return float((edges if len(edges) > n else reference)[n, 0])
    return None


def _locked(run: Run) -> np.ndarray:
    """Steps of wheel lock: R ω < 0.1 v_x from the onset until the stop speed (DESIGN §5)."""
    t, vx = run.t_s, run.truth["vx_mps"]
    wheel = run.radius_m * run.truth["omega_radps"]
    return (t >= run.onset_s) & (t <= stop_end_s(run)) & (wheel < LOCK_SPEED_RATIO * vx)


def wheel_lock_s(run: Run) -> float:
    """Wheel-lock time over every plant step (also those without ECU output)."""
    return float(np.sum(_locked(run)) * run.period_s)


def lock_onset(run: Run) -> tuple[float, float] | None:
    """(t, v_x) at the first step of wheel lock."""
    hits = np.nonzero(_locked(run))[0]
    return (float(run.t_s[hits[0]]), float(run.truth["vx_mps"][hits[0]])) if hits.size else None


def flag_names(run: Run, start_s: float, until_s: float) -> list[str]:
    """The fault flags the ECU raised in ``[start_s, until_s)``, in bit order."""
    t, flags = run.t_s, run.ecu["fault_flags"]
    sel = (t >= start_s - 1e-9) & (t < until_s) & np.isfinite(flags)
    raised = 0
    for value in flags[sel]:
        raised |= int(value)
    return [f.name or "" for f in FaultFlag if f.value & (f.value - 1) == 0 and f & raised]


def fallback_s(run: Run) -> float:
    """Time the ECU spent in the ABS fallback (abs_phase 9)."""
    return float(np.sum(run.ecu["abs_phase"] == 9) * run.period_s)


def response(run: Run) -> str:
    """The ECU's response in words."""
    parts = []
    if run.freeze_s is None:  # lockstep: the ECU's internals are in its own process
        fb = fallback_s(run)
        return (f"ABS fallback {fb * 1e3:.0f} ms" if fb > 0 else "none") + " (internals n/a)"
    if run.relocks:
        parts.append(f"re-lock ×{run.relocks}")
    if run.lock_losses:
        parts.append(f"lock lost ×{run.lock_losses}")
    if run.freeze_s > 0:
        parts.append(f"observers frozen {run.freeze_s * 1e3:.0f} ms")
    if run.resets:
        parts.append(f"observer reset ×{run.resets}")
    if run.restarts:
        parts.append(f"XBS observer diverged, restarted ×{run.restarts}")
    if (fb := fallback_s(run)) > 0:
        parts.append(f"ABS fallback {fb * 1e3:.0f} ms")
    return ", ".join(parts) if parts else "none"


def _params(fault: Mapping[str, Any]) -> str:
    skip = ("kind", "start_s", "end_s")
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in fault.items() if k not in skip)  # fmt: skip


def _row(run: Run, fault: Mapping[str, Any] | None, base: Run | None) -> dict[str, Any]:
    s = run.summary
    stop_end = stop_end_s(run)
    xbs = run.ecu["xbs_switched_adaptive"]
    row: dict[str, Any] = {
        "road": "",
        "kind": "none" if fault is None else fault["kind"],
        "params": "" if fault is None else _params(fault),
        "start_s": None if fault is None else fault["start_s"],
        "end_s": None if fault is None else fault.get("end_s"),
        "efficiency": s["stop"]["efficiency"],
        "xbs_rmse": s["estimation"]["xbs_rmse"]["switched_adaptive"],
        "alpha_rmse": s["estimation"]["alpha_rmse"],
        "xbs_abs_max": float(np.nanmax(np.abs(xbs[run.t_s >= run.onset_s]))),
        "wheel_lock_s": wheel_lock_s(run),
        "summary_wheel_lock_s": s["stop"]["wheel_lock_s"],
        "lock_onset": lock_onset(run),
        "stop_end_s": stop_end,
        "response": response(run),
        "fallback_s": fallback_s(run),
        "freeze_s": run.freeze_s,
        "relocks": run.relocks,
        "resets": run.resets,
        "restarts": run.restarts,
        "transport": s["transport"],
        "mode": run.mode,
        "finished": True,
    }
    if fault is None or base is None:
        row |= {"flags": flag_names(run, 0.0, math.inf)}
        return row
    record = s["faults"][0]
    detected = record["detected_s"]
    start, end = fault["start_s"], fault.get("end_s")
    end_eval = end if end is not None else stop_end
    first = None
    if fault["kind"] in ENCODER_KINDS:
        first = first_difference_s(run.edges, base.edges)
    elif fault["kind"].startswith("sensor_"):
        first = start  # the sensor stage changes every sample of the window
    levels = no_fault_levels(base)
    errs = errors(run)
    n = max(1, round(WINDOW_S / run.period_s))
    i_start = min(int(np.searchsorted(run.t_s, start)), len(run.t_s) - 1)
    omega_start = float(run.truth["omega_radps"][i_start])
    row |= {
        "revolution_s": 2 * math.pi / omega_start if omega_start > 0 else math.inf,
        "detected": detected is not None,
        "detected_s": detected,
        "detect_s": None if detected is None else detected - start,
        "first_injected_s": first,
        "flags": flag_names(run, start, end_eval + FLAGS_AFTER_END_S),
    }
    back = {}
    for name, err, level in zip(ESTIMATES, errs, levels, strict=True):
        row[f"{name}_level"] = level
        back[name] = reconvergence_s(run.t_s, err, level, end_eval, stop_end, n)
        row[f"reconverge_{name}_s"] = back[name]
    row["reconverge_s"] = latest(list(back.values()))
    return row


def unfinished_row(
    road: str, mode: str, fault: Mapping[str, Any] | None, why: str
) -> dict[str, Any]:
    """A run that left no summary: its row says so (issue 14: every run must finish)."""
    return {
        "road": road, "mode": mode, "finished": False, "error": why,
        "kind": "none" if fault is None else fault["kind"],
        "params": "" if fault is None else _params(fault),
        "start_s": None if fault is None else fault["start_s"],
        "end_s": None if fault is None else fault.get("end_s"),
        "detected": False, "detected_s": None, "detect_s": None, "first_injected_s": None,
        "flags": [], "response": f"no summary: {why}", "efficiency": None, "xbs_rmse": None,
        "alpha_rmse": None, "xbs_abs_max": math.nan, "wheel_lock_s": None, "lock_onset": None,
        "reconverge_omega_s": None, "reconverge_alpha_s": None, "reconverge_xbs_s": None,
        "reconverge_s": None, "transport": {},
    }  # fmt: skip


def _reference_reconvergence(
    base: Run, faults: Sequence[Mapping[str, Any]]
) -> dict[float, tuple[float | None, ...]]:
    """The same re-convergence test on the no-fault run, from each fault's end: the floor of
    the measure (the ABS cycles themselves push the windowed errors out of the band); per end
    the times of ω̂, α̂ and XBS."""
    levels = no_fault_levels(base)
    errs = errors(base)
    n = max(1, round(WINDOW_S / base.period_s))
    until = stop_end_s(base)
    ends = sorted({float(f["end_s"]) for f in faults if f.get("end_s") is not None})
    return {
        end: tuple(
            reconvergence_s(base.t_s, err, level, end, until, n)
            for err, level in zip(errs, levels, strict=True)
        )
        for end in ends
    }


def run_faults_bench(
    out_dir: Path | None = None,
    faults: Sequence[Mapping[str, Any]] = FAULTS,
    overrides: Sequence[str] = (),
    controls: Sequence[str] = CONTROLS,
    roads: Sequence[str] = tuple(ROADS),
    modes: Sequence[str] = ("fast",),
) -> list[dict[str, Any]]:
    """Per road of ``roads`` (:data:`ROADS`) and mode of ``modes`` (:data:`MODES`): the
    no-fault row and one row per fault, each judged against the no-fault run of its mode;
    then the first road's no-fault stop with each of ``controls`` (``--set``-style changes,
    fast mode). ``out_dir``: keep each run folder there (``none``, ``<kind>[_<sensor>]``,
    ``none_<i>``; under ``<road>/`` with more than one road, under ``<mode>/`` for a lockstep
    mode);
    ``overrides``: changes of every run (tests)."""
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        raise ValueError(f"unknown mode(s) {', '.join(unknown)}: expected {', '.join(MODES)}")
    with tempfile.TemporaryDirectory(prefix="hil_bench_faults_") as tmp:
        root = Path(out_dir) if out_dir is not None else Path(tmp)
        rows: list[dict[str, Any]] = []
        for road in roads:
            file = ROADS[road]
            for mode in modes:
                where = root / road if len(roads) > 1 else root
                if MODES[mode] is not None:
                    where = where / mode
                base_scenario = load_in_mode(file, [*overrides, "faults=[]"], mode)
                base = run_mode(base_scenario, where / "none", mode)
                if isinstance(base, str):
                    rows.append(unfinished_row(road, mode, None, base))
                    continue  # nothing to judge the faults against
                rows.append(_row(base, None, None) | {"road": road})
                rows[-1]["reconverge_from"] = _reference_reconvergence(base, faults)
                for fault in faults:
                    entry = json.dumps(dict(fault))  # JSON is YAML: the --set value of the list
                    scenario = load_in_mode(file, [*overrides, f"faults=[{entry}]"], mode)
                    run = run_mode(scenario, where / folder(fault), mode)
                    if isinstance(run, str):
                        rows.append(unfinished_row(road, mode, fault, run))
                    else:
                        rows.append(_row(run, fault, base) | {"road": road})
        first = roads[0] if roads else "dry_asphalt"
        where = root / first if len(roads) > 1 else root
        for i, control in enumerate(controls):
            scenario = load_scenario(ROADS[first], [*overrides, "faults=[]", control])
            run = run_one(scenario, where / f"none_{i + 1}")
            rows.append(_row(run, None, None) | {"params": control, "road": first})
    return rows


# -- goals and the table ----------------------------------------------------------------------


def _num(value: float | None, digits: int, scale: float = 1.0) -> str:
    return "–" if value is None else f"{value * scale:.{digits}f}"


def _xbs(rmse: float | None, abs_max: float) -> str:
    """The XBS RMSE; for a diverged observer the largest |XBŜ| it published instead."""
    if rmse is not None and rmse < 1e3:
        return f"{rmse:.2f}"
    if rmse is None and not math.isfinite(abs_max):
        return "–"  # no run to judge (it left no summary)
    return f"diverged (\\|XBŜ\\| up to {abs_max:.0e})"


def _ms(value: float | None) -> str:
    return "not detected" if value is None else f"{value * 1e3:.0f} ms"


def goals(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Each goal of issue 6 the table answers: name, met, and the rows that miss it (with the
    figure). Detection is judged from the fault's start (the goal's wording) and, for encoder
    faults, also from the first edge the fault changed."""
    unfinished = [r for r in rows if not r.get("finished", True)]
    faults = [r for r in rows if r["kind"] != "none" and r.get("finished", True)]
    enc_link = [r for r in faults if r["kind"] in ENCODER_KINDS | LINK_KINDS]
    encoder = [r for r in faults if r["kind"] in ENCODER_KINDS]

    def name(r: Mapping[str, Any]) -> str:
        where = _where(r)
        return f"{r['kind']}@{where}" if where else str(r["kind"])

    def late(r: Mapping[str, Any], t0: float | None) -> str | None:
        d = r["detected_s"]
        goal = DETECT_GOAL_S
        if r["kind"] == "broken_tooth" and t0 == r["start_s"]:
            goal = max(goal, r.get("revolution_s", goal))  # it shows once a revolution
        if d is not None and t0 is not None and d - t0 <= goal + 1e-9:
            return None
        return f"{name(r)} ({_ms(None if d is None or t0 is None else d - t0)})"

    def locked(r: Mapping[str, Any]) -> str | None:
        if not r["wheel_lock_s"]:
            return None
        t, v = r["lock_onset"]
        return (
            f"{name(r)} ({r['wheel_lock_s']:.3f} s from {t:.2f} s at {v:.1f} m/s, "
            f"{t - r['end_s']:+.2f} s after the fault's end)"
        )

    def inefficient(r: Mapping[str, Any]) -> str | None:
        e = r["efficiency"]
        goal = EFFICIENCY_GOAL_STRICT if r.get("road") in STRICT_ROADS else EFFICIENCY_GOAL
        return None if e is not None and e >= goal else f"{name(r)} ({_num(e, 3)})"

    def slow(r: Mapping[str, Any]) -> str | None:
        w, a, x = (r.get(f"reconverge_{e}_s", 0.0) for e in ESTIMATES)
        both = latest([w, a, x])
        if both is not None and both <= RECONVERGE_GOAL_S:
            return None
        return (
            f"{name(r)} (ω̂ {_num(w, 0, 1e3)} ms, α {_num(a, 0, 1e3)} ms, XBS {_num(x, 0, 1e3)} ms)"
        )

    checks = [
        (
            f"encoder and link faults detected within {DETECT_GOAL_S * 1e3:.0f} ms of the start "
            "(a broken tooth: one revolution)",
            [late(r, r["start_s"]) for r in enc_link],
        ),
        (
            f"encoder faults detected within {DETECT_GOAL_S * 1e3:.0f} ms of the first "
            "changed edge",
            [late(r, r["first_injected_s"]) for r in encoder],
        ),
        ("no wheel lock above the stop speed", [locked(r) for r in faults]),
        (
            f"efficiency ≥ {EFFICIENCY_GOAL} (≥ {EFFICIENCY_GOAL_STRICT} on "
            + ", ".join(sorted(STRICT_ROADS))
            + ")",
            [inefficient(r) for r in faults],
        ),
        (
            f"estimates re-converge within {RECONVERGE_GOAL_S * 1e3:.0f} ms of the end",
            [slow(r) for r in faults],
        ),
        (
            "every run finishes with a summary, in every mode and link",
            [f"{name(r)} ({r['error']})" for r in unfinished],
        ),
    ]
    return [{"goal": g, "met": not any(m), "missed_by": [x for x in m if x]} for g, m in checks]


def _where(r: Mapping[str, Any]) -> str:
    """The row's road, and its mode when not fast: ``snow``, ``snow (zenoh)``."""
    road = r.get("road", "")
    mode = r.get("mode", "fast")
    return road if mode == "fast" else f"{road} ({mode})"


def _injected(counts: Mapping[str, int]) -> str:
    done = {k: v for k, v in counts.items() if v and k not in ("offered", "passed")}
    return ", ".join(f"{k} {v}" for k, v in done.items()) or "–"


def format_accounting(rows: Sequence[Mapping[str, Any]]) -> str:
    """What the link-fault injectors did per direction against what the links counted."""
    lines = [
        "| road | fault | injected, sensors → ECU | injected, commands → plant | sent − received "
        "| lost | corrupt | duplicates | reordered |",
        "|---|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        t = r["transport"]
        if r["kind"] not in LINK_KINDS or not t.get("injected"):
            continue
        inj = t["injected"]
        lines.append(
            f"| {_where(r)} | `{r['kind']}` | {_injected(inj['sensors'])} "
            f"| {_injected(inj['commands'])} "
            f"| {t['sent'] - t['received']} | {t['lost']} | {t['corrupt']} "
            f"| {t['duplicates']} | {t['reordered']} |"
        )
    return "\n".join(lines)


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as a Markdown table, then the goals (prints well in a terminal too)."""
    lines = [
        "| road | fault | parameters | window s | detected | detect ms | 1st symptom ms | flags "
        "| ECU response | efficiency | XBS RMSE | α RMSE rad/s² | lock s (at t, v_x) "
        "| re-conv. ms | re-conv. ω̂ ms | re-conv. α ms | re-conv. XBS ms |",
        "|---|---|---|---|---|---:|---:|---|---|---:|---:|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lock = _num(r["wheel_lock_s"], 3)
        if r["lock_onset"] is not None:
            lock += f" ({r['lock_onset'][0]:.2f} s, {r['lock_onset'][1]:.1f} m/s)"
        if r["kind"] == "none":
            cells = ["**none**", r["params"], "", "", "", "", ", ".join(r["flags"]) or "none"]
        else:
            first = r["first_injected_s"]
            cells = [
                f"`{r['kind']}`",
                r["params"],
                f"{r['start_s']:g}–{r['end_s']:g}",
                "yes" if r["detected"] else "**no**",
                _num(r["detect_s"], 0, 1e3),
                "–" if first is None else _num(first - r["start_s"], 0, 1e3),
                ", ".join(r["flags"]) or "none",
            ]
        fault_row = r["kind"] != "none"
        cells = [
            _where(r),
            *cells,
            r["response"],
            _num(r["efficiency"], 3),
            _xbs(r["xbs_rmse"], r["xbs_abs_max"]),
            _num(r["alpha_rmse"], 1),
            lock,
            *(
                _num(r.get(key), 0, 1e3) if fault_row else ""
                for key in ("reconverge_s", *(f"reconverge_{e}_s" for e in ESTIMATES))
            ),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for where in dict.fromkeys(_where(r) for r in rows):
        here = [r for r in rows if _where(r) == where]
        base = next((r for r in here if "alpha_level" in r), None)
        if base is not None:
            lines.append(
                f"{where or 'no-fault'} levels over the stop: ω̂ RMSE "
                f"{base.get('omega_level', math.nan):.2f} rad/s, α̂ RMSE "
                f"{base['alpha_level']:.1f} rad/s², XBS RMSE {base['xbs_level']:.2f}; "
                f"re-converged: the {WINDOW_S * 1e3:.0f} ms moving RMS within "
                f"{RECONVERGE_FACTOR}× of these for {DWELL_S * 1e3:.0f} ms ('–': not before "
                "the stop ended)"
            )
        ref = next((r.get("reconverge_from") for r in here if r["kind"] == "none"), None)
        if ref:
            lines.append(
                "the same test on the no-fault run: "
                + "; ".join(
                    f"from {end:g} s ω̂ {_num(w, 0, 1e3)} ms, α {_num(a, 0, 1e3)} ms, "
                    f"XBS {_num(x, 0, 1e3)} ms"
                    for end, (w, a, x) in ref.items()
                )
            )
    lines.append("")
    for g in goals(rows):
        verdict = "met" if g["met"] else "NOT met: " + "; ".join(g["missed_by"])
        lines.append(f"- {g['goal']}: {verdict}")
    missed = [
        r for r in rows
        if r["kind"] != "none" and r.get("finished", True) and not r.get("detected", True)
    ]  # fmt: skip
    if missed:
        lines += ["", "not detected, and why:"]
        for r in missed:
            why = NOT_OBSERVABLE.get(r["kind"], "no reason known: a detection gap")
            lines.append(f"- `{r['kind']}` ({r['params']}) on {_where(r) or '–'}: {why}")
    if any(r["kind"] in LINK_KINDS for r in rows):
        lines += ["", format_accounting(rows)]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="keep the run folders here")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument(
        "--roads", default=",".join(ROADS), help="comma-separated, of: " + ", ".join(ROADS)
    )
    parser.add_argument("--kinds", default="", help="comma-separated fault kinds (all: empty)")
    parser.add_argument("--no-controls", action="store_true", help="skip the control stops")
    parser.add_argument(
        "--modes",
        default="fast",
        help="comma-separated, of: " + ", ".join(MODES) + " (zenoh, can: lockstep, three "
        "processes, ≈1.3× real time each; run inside scripts/isolated)",
    )
    args = parser.parse_args(argv)
    roads = [r for r in args.roads.split(",") if r]
    unknown = [r for r in roads if r not in ROADS]
    if unknown:
        parser.error(f"unknown road(s) {', '.join(unknown)}: expected {', '.join(ROADS)}")
    modes = [m for m in args.modes.split(",") if m]
    if bad := [m for m in modes if m not in MODES]:
        parser.error(f"unknown mode(s) {', '.join(bad)}: expected {', '.join(MODES)}")
    kinds = {k for k in args.kinds.split(",") if k}
    faults = [f for f in FAULTS if not kinds or f["kind"] in kinds]
    controls = () if args.no_controls else CONTROLS
    rows = run_faults_bench(args.out, faults, controls=controls, roads=roads, modes=modes)
    print(json.dumps(rows, indent=2, default=str) if args.json else format_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
