"""The monitor: records each period's frames, truth and estimates, then writes the run folder.

It is the only part that sees truth and estimates together. Besides the ECU's own XBS
estimates, it re-runs both observers offline on the *true* wheel-acceleration offset, so the
cost of imperfect sensing is visible in the summary (``xbs_rmse.*_true_z1``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hil_bench.clock import TickUnwrapper
from hil_bench.faults.schedule import FaultLog
from hil_bench.faults.spec import FaultSpec
from hil_bench.messages import (
    TIMER_BITS,
    EcuEstimates,
    EncoderEdge,
    PressureSample,
    SensorFrame,
    Truth,
)
from hil_bench.monitor.blueprint import OBSERVERS_VALID
from hil_bench.monitor.observer_validity import DEFAULT_MIN_SPEED_MPS, observers_valid
from hil_bench.monitor.outputs import (
    ECU_CSV_COLUMNS,
    TRUTH_CSV_COLUMNS,
    write_columns_csv,
    write_junit,
    write_summary,
)
from hil_bench.monitor.summary import RunContext, build_summary, transport_counts
from hil_bench.monitor.trace import RunTrace

#: Rows per live Rerun batch: 100 control periods (0.1 s at 1 kHz) keep the viewer current at
#: a few % of a core (docs/monitor.md).
STREAM_ROWS = 100
#: Observers re-run on truth: name -> factory of an object with reset() and
#: step(z1, u_pa_per_s, vx_mps, dt_s) -> estimate with .xbs_hat
OracleFactory = Callable[[], Mapping[str, Any]]


@dataclass(frozen=True)
class MonitorSetup:
    """What the monitor knows of the run (it may know the road: it is the evaluator)."""

    context: RunContext
    timer_tick_s: float
    control_period_s: float
    gamma_nm_per_bar: float
    mu_peak_at: Callable[[float], float]  #: road's peak |μ| in force at a time
    theta_true_at: Callable[[float], tuple[float, float]]  #: (c, d) in force at a time
    oracles: OracleFactory | None = None
    ideal_distance: Callable[[float], float | None] = lambda v_onset_mps: None  #: DESIGN §5
    fault_specs: tuple[FaultSpec, ...] = ()  #: the injected faults, scored against ECU flags
    extra_summary: Mapping[str, Any] = field(default_factory=dict)
    #: the XBS observers' freezing speed (``ecu.xbs_observer.min_speed_mps``), for the display
    observer_min_speed_mps: float = DEFAULT_MIN_SPEED_MPS


class Monitor:
    def __init__(self, setup: MonitorSetup, rerun: Any | None = None) -> None:
        self.setup = setup
        self.rerun = rerun
        self.trace = RunTrace()
        self._unwrap = TickUnwrapper(TIMER_BITS)
        self._pressure_meas: dict[int, float] = {}
        #: per-node link counters (inproc runs through links); folded into the summary
        self.link_stats: dict[str, dict[str, Any]] = {}
        #: what the link-fault injectors did, per direction (reported next to the link counts)
        self.injected: dict[str, dict[str, int]] = {}
        self._streamed: set[int] = set()  #: steps already sent to Rerun
        self._ready: list[int] = []  #: steps with truth and estimates, not yet streamed

    def add_live(self, msg: Truth | EcuEstimates) -> None:
        """A row of the best-effort live path (over a link): keep it, stream complete rows."""
        trace = self.trace
        if isinstance(msg, Truth):
            trace.add_truth(msg)
            other: dict[int, Any] = trace.ecu
        else:
            trace.add_ecu(msg)
            other = trace.truth
        if msg.step in other and msg.step not in self._streamed:
            self._ready.append(msg.step)
        self.stream()

    def record(self, frame: SensorFrame, truth: Truth, est: EcuEstimates | None) -> None:
        """Record one period in process (inproc): sensor frame, truth and the ECU's output."""
        self.add_edges(frame.edges)
        self.add_pressure(frame.period_end.step, frame.pressure)
        self.trace.add_truth(truth)
        if est is not None:
            self.trace.add_ecu(est)

    def add_edges(self, edges: tuple[EncoderEdge, ...] | list[EncoderEdge]) -> None:
        self.trace.add_edges(tuple(edges), self.setup.timer_tick_s, self._unwrap)

    def add_pressure(self, step: int, sample: PressureSample | None) -> None:
        if sample is not None and sample.valid:
            self._pressure_meas[step] = sample.pressure_bar

    def columns(self, steps: list[int] | None = None) -> dict[str, np.ndarray]:
        """The trace as named series (the CSV and Rerun column names), all steps or ``steps``."""
        raw = self.trace.columns(steps)
        s = self.setup
        truth = {
            name: raw[f"truth.{name}"] for name in (*TRUTH_CSV_COLUMNS, "ax_mps2", "distance_m")
        }
        z1_true = s.context.radius_m * truth["alpha_radps2"] - truth["ax_mps2"]
        theta = np.array([s.theta_true_at(t) for t in truth["t_s"]]).reshape(-1, 2)
        steps = raw["step"].tolist()
        ecu = {name: raw[f"ecu.{name}"] for name in ECU_CSV_COLUMNS}
        ecu |= {
            "omega_raw_radps": raw["ecu.omega_raw_radps"],
            "alpha_raw_radps2": raw["ecu.alpha_raw_radps2"],
            "theta_c": raw["ecu.theta_c"],
            "theta_d": raw["ecu.theta_d"],
            "fault_flags": raw["ecu.fault_flags"],
            "pe_eig_min": raw["ecu.pe_eig_min"],
            "pe_eig_max": raw["ecu.pe_eig_max"],
            "xbs_switched_adaptive_valid": raw["ecu.xbs_switched_adaptive_valid"],
            "xbs_augmented_state_valid": raw["ecu.xbs_augmented_state_valid"],
        }
        return {
            "truth": truth
            | {"z1_true_mps2": z1_true, "theta_c_true": theta[:, 0], "theta_d_true": theta[:, 1]},
            "ecu": ecu
            | {
                "pressure_meas_bar": np.array([self._pressure_meas.get(k, np.nan) for k in steps]),
                "wheel_speed_mps": s.context.radius_m * ecu["omega_radps"],
            },
            "raw": raw,
        }

    def _oracle_xbs(self, truth: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Both observers on the true z1, slip, v̇_x and pressure rate (the sensing-free bound)."""
        if self.setup.oracles is None:
            return {}
        observers = self.setup.oracles()
        dt = self.setup.control_period_s
        # the ECU's input: the backward difference of the pressure over each period, in Pa/s
        u = np.diff(truth["pressure_bar"], prepend=truth["pressure_bar"][:1]) * 1e5 / dt
        columns = zip(
            truth["z1_true_mps2"], u, truth["vx_mps"], truth["slip"], truth["ax_mps2"], strict=True
        )
        rows = [tuple(map(float, row)) for row in columns]
        out: dict[str, np.ndarray] = {}
        for name, obs in observers.items():
            obs.reset()
            out[f"{name}_true_z1"] = np.array(
                [obs.step(z1, ui, vx, dt, slip, ax).xbs_hat for z1, ui, vx, slip, ax in rows]
            )
        return out

    def finish(self, run_dir: Path | None, wall_s: float) -> dict[str, Any]:
        """Compute the summary; write the run folder if ``run_dir`` is given."""
        s = self.setup
        cols = self.columns()
        truth, ecu, raw = cols["truth"], cols["ecu"], cols["raw"]
        oracle = self._oracle_xbs(truth)
        mu_peak = np.array([s.mu_peak_at(t) for t in truth["t_s"]])
        theta_true = s.theta_true_at(float(truth["t_s"][-1])) if len(truth["t_s"]) else None
        onset = np.nonzero(truth["t_s"] >= s.context.onset_s)[0]
        v_onset = float(truth["vx_mps"][onset[0]]) if onset.size else None
        ideal = s.ideal_distance(v_onset) if v_onset is not None else None
        log = FaultLog(s.fault_specs)
        for t, flags in zip(raw["ecu.t_s"], raw["ecu.fault_flags"], strict=True):
            if np.isfinite(flags):
                log.update(float(t), int(flags))
        context = replace(s.context, ideal_distance_m=ideal, faults=log.records())
        if self.link_stats:
            stats = transport_counts(self.link_stats) | {"injected": self.injected}
            context = replace(context, transport_stats=stats)
        summary = build_summary(context, raw, mu_peak, oracle, theta_true, s.theta_true_at)
        sim_s = float(truth["t_s"][-1]) if len(truth["t_s"]) else 0.0
        if summary["timing"]["realtime_factor"] is None and wall_s > 0:
            summary["timing"]["realtime_factor"] = sim_s / wall_s
        summary |= dict(s.extra_summary)
        if run_dir is not None:
            run_dir.mkdir(parents=True, exist_ok=True)
            write_summary(run_dir, summary)
            write_columns_csv(run_dir / "truth.csv", truth)
            write_columns_csv(run_dir / "ecu.csv", ecu | oracle)
            write_columns_csv(
                run_dir / "edges.csv",
                {
                    "t_s": np.asarray(self.trace.edges_t_s),
                    "count": np.asarray(self.trace.edges_count),
                },
            )
            write_junit(run_dir, s.context.scenario, summary["checks"], wall_s)
        if self.rerun is not None:
            self.log_rerun(truth, ecu | oracle, summary)
        return summary

    def stream(self) -> None:
        """Live view: send the complete rows (truth and estimates) that arrived since the last
        call, every ``STREAM_ROWS`` of them; rows lost on the live path come at the finish."""
        if self.rerun is None or len(self._ready) < STREAM_ROWS:
            return
        new = sorted(set(self._ready) - self._streamed)
        self._ready = []
        if new:  # only the new rows: the whole trace each batch would grow quadratically
            self._streamed.update(new)
            cols = self.columns(new)
            self._send_rows(cols["truth"], cols["ecu"])

    def log_rerun(
        self, truth: Mapping[str, np.ndarray], ecu: Mapping[str, np.ndarray], summary: Mapping
    ) -> None:
        """Every row not yet streamed (in one batch), the edges, and the fault events."""
        streamed = self._streamed
        keep: slice | np.ndarray = slice(None)
        if streamed:  # the rows come in step order (RunTrace.columns)
            steps = sorted(self.trace.truth)
            keep = np.fromiter((k not in streamed for k in steps), bool, len(steps))
        self._send_rows(
            {k: v[keep] for k, v in truth.items()}, {k: v[keep] for k, v in ecu.items()}
        )
        streamed.update(self.trace.truth)
        self.rerun.log_edges(np.asarray(self.trace.edges_t_s))
        for fault in summary["faults"]:
            self.rerun.log_event(fault["start_s"], "fault", f"{fault['kind']} injected")
            if fault.get("detected_s") is not None:
                self.rerun.log_event(fault["detected_s"], "fault", f"{fault['kind']} detected")

    def _send_rows(self, truth: Mapping[str, np.ndarray], ecu: Mapping[str, np.ndarray]) -> None:
        t = truth["t_s"]
        if not len(t):
            return
        series = {k: v for k, v in truth.items() if k != "t_s"}
        series |= {
            (
                "omega_est_radps"
                if k == "omega_radps"
                else "alpha_est_radps2"
                if k == "alpha_radps2"
                else k
            ): v
            for k, v in ecu.items()
            if k != "t_s"
        }
        series["wheel_speed_true_mps"] = self.setup.context.radius_m * truth["omega_radps"]
        ctx = self.setup.context
        series[OBSERVERS_VALID] = observers_valid(
            t,
            truth["vx_mps"],
            onset_s=ctx.onset_s,
            stop_speed_mps=ctx.stop_speed_mps,
            braking=ctx.braking,
            min_speed_mps=self.setup.observer_min_speed_mps,
        )
        self.rerun.log_columns(t, series)
