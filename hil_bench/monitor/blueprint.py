"""Where each monitor trace goes in Rerun, and the viewer layout (blueprint) that shows it.

The series table maps a run's CSV column name (DESIGN §5: ``truth.csv``, ``ecu.csv``) to an
entity path ``/<plot>/<key>``, a legend label and a colour; each plot is one time-series view.
A key not in the table is still logged, under ``/other/<key>``, so new series appear without a
code change. Colours carry one meaning across plots: grey = truth (mid grey, drawn wider, so it
reads on the viewer's light and dark themes alike), orange = raw time-stamping, blue = the
compensated estimate / switched adaptive observer, magenta = the augmented-state baseline,
yellow = command, green = measurement.

A plot may open on a fixed y-range where the physical quantity bounds it (XBS, ĉ, d̂: see the
constants below), so that an outlier cannot stretch the axis and hide the comparison; series
marked ``observer`` are not drawn where the observers are not valid (:data:`OBSERVERS_VALID`,
decided in :mod:`hil_bench.monitor.observer_validity`).

This module is data plus one builder; ``rerun`` is imported only when a blueprint is built or an
unknown key is escaped, so the table can be read without loading the SDK.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from hil_bench.estimators.switched_adaptive import SwitchedAdaptiveParams

if TYPE_CHECKING:
    import rerun.blueprint as rrb

#: The timeline every sample is logged on: plant time (the rig's capture timer), a duration.
TIMELINE = "plant_time"
#: Entity subtree of the event text log (one child per event kind).
EVENTS_ROOT = "/events"
#: Entity subtree for series whose key is not in :data:`SERIES`.
OTHER_ROOT = "/other"
#: Entity of the encoder edge-interval points (:meth:`RerunSink.log_edges`).
EDGE_INTERVAL_ENTITY = "/encoder/edge_interval_us"
#: Column of :meth:`RerunSink.log_columns` that says where the XBS observers are valid (1) or
#: not (0): the series marked ``observer`` get a gap there instead of a line. It is not drawn.
OBSERVERS_VALID = "observers_valid"

Rgb = tuple[int, int, int]

TRUE: Rgb = (128, 128, 128)
TRUE_ALT: Rgb = (95, 95, 95)
RAW: Rgb = (255, 140, 0)
EST: Rgb = (30, 160, 255)
AUG: Rgb = (225, 80, 210)
CMD: Rgb = (255, 215, 0)
MEAS: Rgb = (60, 200, 90)
RED: Rgb = (240, 60, 60)


@dataclass(frozen=True, slots=True)
class Plot:
    """One time-series view: the entity subtree ``/<group>``, its title with the y unit, and the
    y-axis range it opens with (None: fitted to the data)."""

    group: str
    title: str
    y_range: tuple[float, float] | None = None


@dataclass(frozen=True, slots=True)
class Series:
    """One named trace: its plot, its legend label and colour, and how samples are joined."""

    group: str
    label: str
    color: Rgb
    step: bool = False  #: True for piecewise-constant signals (ABS phase): drawn as steps
    truth: bool = False  #: plant truth: drawn wider, underneath the estimates' colours
    #: an XBS observer's output: not drawn where the observers are not valid (OBSERVERS_VALID)
    observer: bool = False

    @property
    def width(self) -> float:
        return 2.5 if self.truth else 1.5

    def entity(self, key: str) -> str:
        return f"/{self.group}/{key}"


#: y-axis of the XBS view. Burckhardt roads (DESIGN §2, Kiencke & Nielsen's table): the XBS
#: dμ/dλ = c1·c2·e^(−c2·κ) − c3 runs from c1·c2 − c3 at zero slip (30.19 on dry asphalt, the
#: largest preset) down to ≈ −c3 at full slip (−0.67 on dry cobblestone, the lowest); the margin
#: shows estimates that are a few units off, and no end-of-stop spike can stretch the axis.
XBS_RANGE = (-5.0, 40.0)
_BOX = SwitchedAdaptiveParams()
#: y-axes of ĉ and d̂: the switched adaptive observer's projection box (θ̂ never leaves it), from
#: 0, so a bound-hitting estimate shows as such. c and d have their own views: c = c2 is 6–306
#: over the presets, d = c2·c3 is 0–12.5.
THETA_C_RANGE = (0.0, _BOX.theta_c_max)
THETA_D_RANGE = (_BOX.theta_d_min, _BOX.theta_d_max)

PLOTS: dict[str, Plot] = {
    p.group: p
    for p in (
        Plot("speeds", "Speeds: drum v_x vs wheel R·ω [m/s]"),
        Plot("wheel_accel", "Wheel acceleration [rad/s²]"),
        Plot("slip", "Slip λ = (Rω − v_x)/v_x [–]"),
        Plot("mu", "Friction coefficient μ [–]"),
        Plot("xbs", "XBS dμ/dλ: true vs observers [–]", XBS_RANGE),
        Plot("theta_c", "ĉ vs c (true) [–]", THETA_C_RANGE),
        Plot("theta_d", "d̂ vs d (true) [–]", THETA_D_RANGE),
        Plot("pressure", "Brake pressure [bar]"),
        Plot("abs_phase", "ABS phase"),
        Plot("wheel_speed", "Wheel angular speed [rad/s]"),
        Plot("accel_offset", "z1 = Rω̇ − v̇_x [m/s²]"),
        Plot("pe", "Persistency of excitation: eig M(t)"),
        Plot("encoder", "Encoder edge interval [µs]"),
        Plot("brake_torque", "Brake torque [N·m]"),
        Plot("link/frames", "Link frames [count]"),
        Plot("link/bus_load", "Bus load [fraction]"),
        Plot("other", "Other series"),
    )
}

#: CSV column name → where and how it is drawn. Truth keys first, then the ECU's.
SERIES: dict[str, Series] = {
    # plant truth (truth.csv)
    "vx_mps": Series("speeds", "drum v_x (true)", TRUE, truth=True),
    "wheel_speed_true_mps": Series("speeds", "wheel R·ω (true)", TRUE_ALT, truth=True),
    "omega_radps": Series("wheel_speed", "ω (true)", TRUE, truth=True),
    "alpha_radps2": Series("wheel_accel", "α (true)", TRUE, truth=True),
    "slip": Series("slip", "λ (true)", TRUE, truth=True),
    "mu": Series("mu", "μ (true)", TRUE, truth=True),
    "xbs": Series("xbs", "XBS (true)", TRUE, truth=True),
    "pressure_bar": Series("pressure", "actual (true)", TRUE, truth=True),
    "brake_torque_nm": Series("brake_torque", "brake torque (true)", TRUE, truth=True),
    # ECU (ecu.csv)
    "wheel_speed_mps": Series("speeds", "wheel R·ω̂ (ECU)", EST),
    "omega_raw_radps": Series("wheel_speed", "ω̂ raw time-stamping", RAW),
    "omega_est_radps": Series("wheel_speed", "ω̂ compensated", EST),
    "alpha_raw_radps2": Series("wheel_accel", "α̂ raw time-stamping", RAW),
    "alpha_est_radps2": Series("wheel_accel", "α̂ compensated", EST),
    "z1_true_mps2": Series("accel_offset", "z1 (true)", TRUE, truth=True),
    "ax_mps2": Series("accel_offset", "drum v̇_x (true)", TRUE_ALT, truth=True),
    "z1_mps2": Series("accel_offset", "ẑ1 (ECU)", EST),
    "xbs_switched_adaptive": Series("xbs", "switched adaptive observer", EST, observer=True),
    "xbs_augmented_state": Series("xbs", "augmented-state observer", AUG, observer=True),
    # the monitor's oracles: both observers fed the true z1 and pressure rate
    "switched_adaptive_true_z1": Series(
        "xbs", "switched adaptive on true z1", (130, 200, 255), observer=True
    ),
    "augmented_state_true_z1": Series(
        "xbs", "augmented-state on true z1", (240, 165, 230), observer=True
    ),
    "theta_c": Series("theta_c", "ĉ (switched adaptive)", EST, observer=True),
    "theta_c_true": Series("theta_c", "c (true)", TRUE, truth=True),
    "theta_d": Series("theta_d", "d̂ (switched adaptive)", EST, observer=True),
    "theta_d_true": Series("theta_d", "d (true)", TRUE, truth=True),
    "pressure_cmd_bar": Series("pressure", "command", CMD),
    "pressure_meas_bar": Series("pressure", "measured (sensor)", MEAS),
    "abs_phase": Series("abs_phase", "ABS phase", CMD, step=True),
    "pe_eig_min": Series("pe", "λ_min", EST),
    "pe_eig_max": Series("pe", "λ_max", AUG),
}

#: The encoder edge intervals (:meth:`RerunSink.log_edges`), drawn as points.
EDGE_INTERVAL = Series("encoder", "edge interval", EST)

#: Link statistics (:meth:`RerunSink.log_link_stats`): counters on one plot, bus load on another.
LINK_SERIES: dict[str, Series] = {
    "sent": Series("link/frames", "sent", TRUE_ALT),
    "received": Series("link/frames", "received", MEAS),
    "lost": Series("link/frames", "lost", RED),
    "corrupt": Series("link/frames", "corrupt", RAW),
    "duplicates": Series("link/frames", "duplicates", AUG),
    "reordered": Series("link/frames", "reordered", CMD),
    "bus_load": Series("link/bus_load", "bus load", EST),
}

#: Event kind (:meth:`RerunSink.log_event`) → text-log level; kinds not listed are INFO.
EVENT_LEVELS: dict[str, str] = {
    "fault": "WARN",
    "fault_injected": "WARN",
    "fault_detected": "WARN",
    "fault_cleared": "INFO",
    "watchdog": "ERROR",
    "error": "ERROR",
    "phase": "DEBUG",
}

#: The viewer's tabs: name → plot groups, in grid order.
TABS: dict[str, tuple[str, ...]] = {
    "ABS": (
        "speeds",
        "wheel_accel",
        "slip",
        "mu",
        "xbs",
        "theta_c",
        "theta_d",
        "pressure",
        "abs_phase",
    ),
    "Estimators & sensors": (
        "wheel_speed",
        "wheel_accel",
        "accel_offset",
        "pe",
        "encoder",
        "brake_torque",
    ),
    "Link & other": ("link/frames", "link/bus_load", "other"),
}


def series_entity(key: str) -> str:
    """Entity path of the series named ``key`` (a CSV column name)."""
    spec = SERIES.get(key)
    if spec is not None:
        return spec.entity(key)
    from rerun import escape_entity_path_part

    return f"{OTHER_ROOT}/{escape_entity_path_part(key)}"


def link_entity(key: str) -> str:
    """Entity path of link statistic ``key``; unknown statistics join the frame counters."""
    spec = LINK_SERIES.get(key)
    group = spec.group if spec is not None else "link/frames"
    from rerun import escape_entity_path_part

    return f"/{group}/{escape_entity_path_part(key)}"


def event_entity(kind: str) -> str:
    """Entity path of the text log for events of ``kind``."""
    from rerun import escape_entity_path_part

    return f"{EVENTS_ROOT}/{escape_entity_path_part(kind)}"


def build_blueprint() -> rrb.Blueprint:
    """The default viewer layout: tabs of time-series grids, the event log on the right."""
    import rerun.blueprint as rrb

    def view(group: str) -> rrb.TimeSeriesView:
        plot = PLOTS[group]
        return rrb.TimeSeriesView(
            origin=f"/{group}",
            name=plot.title,
            plot_legend=rrb.PlotLegend(corner="RightTop"),
            axis_y=None if plot.y_range is None else rrb.ScalarAxis(range=plot.y_range),
        )

    tabs = [
        rrb.Grid(*(view(g) for g in groups), grid_columns=3, name=name)
        for name, groups in TABS.items()
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(*tabs, active_tab=0),
            rrb.TextLogView(origin=EVENTS_ROOT, name="Events"),
            column_shares=[3, 1],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
        auto_layout=False,
        auto_views=False,
    )
