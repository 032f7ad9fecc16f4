"""RerunSink in ``save`` and ``off`` modes: a real .rrd written by the Rerun SDK and read back
with ``rerun.chunk`` — entities, sample counts, times, values, gaps, styles and the blueprint
with its y-axis ranges; and the demo stop's recording, where no observer estimate is drawn
after the stop."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from hil_bench.estimators.switched_adaptive import SwitchedAdaptiveParams
from hil_bench.monitor.blueprint import OBSERVERS_VALID, PLOTS, SERIES, TABS
from hil_bench.monitor.observer_validity import observers_valid
from hil_bench.monitor.rerun_read import read_rrd
from hil_bench.monitor.rerun_sink import RerunSink

N = 4000
DT_S = 1e-3
#: every key the monitor is documented to send (DESIGN §5 CSV columns), written out by hand
TRUTH_KEYS = [
    "vx_mps",
    "omega_radps",
    "alpha_radps2",
    "slip",
    "mu",
    "xbs",
    "pressure_bar",
    "brake_torque_nm",
]
ECU_KEYS = [
    "omega_raw_radps",
    "alpha_raw_radps2",
    "omega_est_radps",
    "alpha_est_radps2",
    "z1_mps2",
    "z1_true_mps2",
    "xbs_switched_adaptive",
    "xbs_augmented_state",
    "theta_c",
    "theta_d",
    "theta_c_true",
    "theta_d_true",
    "pressure_cmd_bar",
    "pressure_meas_bar",
    "abs_phase",
    "wheel_speed_mps",
    "pe_eig_min",
    "pe_eig_max",
]


def make_columns(seed: int = 7) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT_S
    cols = {k: rng.standard_normal(N) for k in (*TRUTH_KEYS, *ECU_KEYS)}
    cols["omega_est_radps"][:25] = np.nan  # compensation not locked yet: "empty" samples
    cols["xbs_switched_adaptive"][1000:1010] = np.nan
    cols["xbs_augmented_state"][1020:1030] = np.nan  # across a batch boundary (1022) below
    cols["abs_phase"] = rng.integers(0, 6, N)  # integers are logged as scalars too
    cols["drum_speed_filtered_mps"] = rng.standard_normal(N)  # a key the table does not know
    return t, cols


def packed_rgba(rgb: tuple[int, int, int]) -> int:
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def test_save_round_trip_entities_counts_times_values(tmp_path):
    t, cols = make_columns()
    with RerunSink("save", out_dir=tmp_path, recording_name="abs_dry_asphalt") as sink:
        sink.log_columns(t, cols)
    rrd = read_rrd(tmp_path / "run.rrd")
    assert rrd.recording_name == "abs_dry_asphalt"

    # the known series sit on the plots they belong to (paths written out by hand)
    for key, entity in {
        "vx_mps": "/speeds/vx_mps",
        "wheel_speed_mps": "/speeds/wheel_speed_mps",
        "alpha_raw_radps2": "/wheel_accel/alpha_raw_radps2",
        "alpha_est_radps2": "/wheel_accel/alpha_est_radps2",
        "alpha_radps2": "/wheel_accel/alpha_radps2",
        "slip": "/slip/slip",
        "mu": "/mu/mu",
        "xbs": "/xbs/xbs",
        "xbs_switched_adaptive": "/xbs/xbs_switched_adaptive",
        "xbs_augmented_state": "/xbs/xbs_augmented_state",
        "theta_c_true": "/theta_c/theta_c_true",
        "theta_d": "/theta_d/theta_d",
        "pressure_cmd_bar": "/pressure/pressure_cmd_bar",
        "pressure_meas_bar": "/pressure/pressure_meas_bar",
        "pressure_bar": "/pressure/pressure_bar",
        "abs_phase": "/abs_phase/abs_phase",
        "drum_speed_filtered_mps": "/other/drum_speed_filtered_mps",
    }.items():
        assert entity in rrd.scalars, key
    assert sorted(e for e in rrd.scalars if e.startswith("/xbs/")) == [
        "/xbs/xbs",
        "/xbs/xbs_augmented_state",
        "/xbs/xbs_switched_adaptive",
    ]
    assert len(rrd.scalars) == len(cols)

    t_ns_expected = np.arange(N, dtype=np.int64) * 1_000_000  # k ms exactly, no truncation
    for key, values in cols.items():
        entity = SERIES[key].entity(key) if key in SERIES else f"/other/{key}"
        t_ns, v = rrd.scalars[entity]
        finite = np.isfinite(values.astype(float))
        assert len(v) == finite.sum(), key
        np.testing.assert_array_equal(t_ns, t_ns_expected[finite], err_msg=key)
        np.testing.assert_array_equal(v, values[finite].astype(float), err_msg=key)
    assert len(rrd.scalars["/wheel_speed/omega_est_radps"][1]) == N - 25
    assert len(rrd.scalars["/xbs/xbs_switched_adaptive"][1]) == N - 10
    # the line breaks at the first missing sample after a drawn one; leading NaNs need no break
    np.testing.assert_array_equal(rrd.gaps["/xbs/xbs_switched_adaptive"], [1000 * 1_000_000])
    assert "/wheel_speed/omega_est_radps" not in rrd.gaps
    np.testing.assert_array_equal(rrd.gaps["/xbs/xbs_augmented_state"], [1020 * 1_000_000])
    assert set(rrd.gaps) == {"/xbs/xbs_switched_adaptive", "/xbs/xbs_augmented_state"}

    # styles: legend label, colour, step drawing for the ABS phase
    vx = rrd.styles["/speeds/vx_mps"]
    assert vx["SeriesLines:names"] == "drum v_x (true)"
    assert vx["SeriesLines:colors"] == packed_rgba((128, 128, 128))
    assert rrd.styles["/xbs/xbs_augmented_state"]["SeriesLines:names"] == (
        "augmented-state observer"
    )
    assert rrd.styles["/abs_phase/abs_phase"]["SeriesLines:interpolation_mode"] == 2  # StepAfter
    assert rrd.styles["/other/drum_speed_filtered_mps"]["SeriesLines:names"] == (
        "drum_speed_filtered_mps"
    )


def test_batches_give_the_same_recording_as_one_call(tmp_path):
    t, cols = make_columns(seed=3)
    with RerunSink("save", out_dir=tmp_path / "whole") as sink:
        sink.log_columns(t, cols)
    with RerunSink("save", out_dir=tmp_path / "batched") as sink:
        for i in range(0, N, 73):  # realtime mode: a batch every few tens of ms
            sink.log_columns(t[i : i + 73], {k: v[i : i + 73] for k, v in cols.items()})
    whole = read_rrd(tmp_path / "whole" / "run.rrd")
    batched = read_rrd(tmp_path / "batched" / "run.rrd")
    assert whole.scalars.keys() == batched.scalars.keys()
    for entity, (t_ns, v) in whole.scalars.items():
        np.testing.assert_array_equal(batched.scalars[entity][0], t_ns)
        np.testing.assert_array_equal(batched.scalars[entity][1], v)
    # a gap that starts on a batch's first sample still breaks the line drawn in the batch before
    assert (
        whole.gaps.keys()
        == batched.gaps.keys()
        == {
            "/xbs/xbs_switched_adaptive",
            "/xbs/xbs_augmented_state",
        }
    )
    for entity, t_ns in whole.gaps.items():
        np.testing.assert_array_equal(batched.gaps[entity], t_ns)


def test_events_link_stats_and_edges(tmp_path):
    with RerunSink("save", out_dir=tmp_path) as sink:
        sink.log_event(0.25, "fault", "missing_edges injected")
        sink.log_event(0.2625, "fault", "missing_edges detected")
        sink.log_event(1.5, "watchdog", "commands stale: safe pressure")
        sink.log_event(0.3, "phase", "release")
        sink.log_link_stats(0.1, {"sent": 100, "received": 99, "lost": 1, "bus_load": 0.42})
        sink.log_link_stats(0.2, {"sent": 200, "received": 198, "lost": 2, "bus_load": 0.43})
        sink.log_link_stats(0.2, {"latency_p99_ms": 0.8, "corrupt": float("nan")})
        sink.log_edges(np.array([0.0010, 0.0015, 0.0021]))
        sink.log_edges(np.array([0.0030]))  # the interval spans the two calls
    rrd = read_rrd(tmp_path / "run.rrd")
    assert rrd.texts["/events/fault"] == [
        (250_000_000, "WARN", "missing_edges injected"),
        (262_500_000, "WARN", "missing_edges detected"),
    ]
    assert rrd.texts["/events/watchdog"] == [
        (1_500_000_000, "ERROR", "commands stale: safe pressure")
    ]
    assert rrd.texts["/events/phase"] == [(300_000_000, "DEBUG", "release")]
    t_ns, sent = rrd.scalars["/link/frames/sent"]
    np.testing.assert_array_equal(t_ns, [100_000_000, 200_000_000])
    np.testing.assert_array_equal(sent, [100.0, 200.0])
    np.testing.assert_array_equal(rrd.scalars["/link/frames/lost"][1], [1.0, 2.0])
    np.testing.assert_array_equal(rrd.scalars["/link/bus_load/bus_load"][1], [0.42, 0.43])
    np.testing.assert_array_equal(rrd.scalars["/link/frames/latency_p99_ms"][1], [0.8])
    assert "/link/frames/corrupt" not in rrd.scalars  # NaN: nothing to draw
    t_ns, dt_us = rrd.scalars["/encoder/edge_interval_us"]
    np.testing.assert_array_equal(t_ns, [1_500_000, 2_100_000, 3_000_000])
    np.testing.assert_allclose(dt_us, [500.0, 600.0, 900.0], rtol=0, atol=1e-9)


def test_blueprint_is_in_the_file(tmp_path):
    with RerunSink("save", out_dir=tmp_path) as sink:
        sink.log_columns(np.array([0.0]), {"vx_mps": np.array([25.0])})
    rrd = read_rrd(tmp_path / "run.rrd")
    views = set(rrd.views)
    for cls, name, origin in [
        ("TimeSeries", "Speeds: drum v_x vs wheel R·ω [m/s]", "/speeds"),
        ("TimeSeries", "Wheel acceleration [rad/s²]", "/wheel_accel"),
        ("TimeSeries", "Slip λ = (Rω − v_x)/v_x [–]", "/slip"),
        ("TimeSeries", "Friction coefficient μ [–]", "/mu"),
        ("TimeSeries", "XBS dμ/dλ: true vs observers [–]", "/xbs"),
        ("TimeSeries", "ĉ vs c (true) [–]", "/theta_c"),
        ("TimeSeries", "d̂ vs d (true) [–]", "/theta_d"),
        ("TimeSeries", "Brake pressure [bar]", "/pressure"),
        ("TimeSeries", "ABS phase", "/abs_phase"),
        ("TimeSeries", "Link frames [count]", "/link/frames"),
        ("TimeSeries", "Bus load [fraction]", "/link/bus_load"),
        ("TextLog", "Events", "/events"),
    ]:
        assert (cls, name, origin) in views
    # every series of the table is drawn by some view, and every tab made it into the file
    origins = {origin for _, _, origin in rrd.views}
    assert {f"/{s.group}" for s in SERIES.values()} <= origins
    assert {f"/{g}" for g in PLOTS} <= origins
    assert set(TABS) <= set(rrd.containers)
    # the wheel acceleration plot appears on two tabs; all other plots once, plus the event log
    assert len(rrd.views) == sum(len(g) for g in TABS.values()) + 1


def test_off_writes_nothing(tmp_path):
    sink = RerunSink("off", out_dir=tmp_path)
    t, cols = make_columns()
    sink.log_columns(t, cols)
    sink.log_edges(t)
    sink.log_event(0.1, "fault", "x")
    sink.log_link_stats(0.1, {"sent": 1})
    sink.close()
    sink.close()
    assert list(tmp_path.iterdir()) == []
    assert sink.rrd_path is None and sink.viewer_url is None


def test_off_does_not_import_the_sdk():
    code = (
        "import sys, numpy as np\n"
        "from hil_bench.monitor.rerun_sink import RerunSink\n"
        "s = RerunSink('off'); s.log_columns(np.zeros(2), {'slip': np.zeros(2)}); s.close()\n"
        "assert 'rerun' not in sys.modules, 'rerun imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_invalid_arguments(tmp_path):
    with pytest.raises(ValueError, match=r"valid modes: off, spawn, save, serve-web, connect"):
        RerunSink("web")
    with pytest.raises(ValueError, match="needs out_dir"):
        RerunSink("save")
    with RerunSink("save", out_dir=tmp_path) as sink:
        with pytest.raises(ValueError, match="'slip' has shape"):
            sink.log_columns(np.arange(3.0), {"slip": np.zeros(4)})
        with pytest.raises(ValueError, match="one-dimensional"):
            sink.log_columns(np.zeros((2, 2)), {})


@pytest.mark.parametrize("mode", ["off", "save"])
def test_logging_after_close_is_an_error(tmp_path, mode):
    sink = RerunSink(mode, out_dir=tmp_path)
    sink.close()
    with pytest.raises(RuntimeError, match="closed"):
        sink.log_columns(np.zeros(1), {"slip": np.zeros(1)})
    with pytest.raises(RuntimeError, match="closed"):
        sink.log_event(0.0, "phase", "apply")


def burckhardt_xbs(c1: float, c2: float, c3: float, kappa: np.ndarray) -> np.ndarray:
    """dμ/dλ of μ(κ) = −(c1 (1 − e^(−c2 κ)) − c3 κ), κ = −λ (DESIGN §2), by hand."""
    return c1 * c2 * np.exp(-c2 * kappa) - c3


def test_views_open_on_ranges_that_fit_the_quantities(tmp_path):
    from hil_bench.plant.tyre import ROAD_PRESETS

    with RerunSink("save", out_dir=tmp_path) as sink:
        sink.log_columns(np.array([0.0]), {"xbs": np.array([30.0])})
    ranges = read_rrd(tmp_path / "run.rrd").y_ranges
    assert ranges == {"/xbs": (-5.0, 40.0), "/theta_c": (0.0, 400.0), "/theta_d": (0.0, 50.0)}
    # every road's XBS over the whole slip range fits the XBS view, with room for estimate error
    kappa = np.linspace(0.0, 1.0, 10_001)
    for name, road in ROAD_PRESETS.items():
        xbs = burckhardt_xbs(road.c1, road.c2, road.c3, kappa)
        # at least 4 below and 9 above the curve: margin for estimates a few units off
        assert xbs.min() > -5.0 + 4.0 and xbs.max() < 40.0 - 9.0, name
        # θ = (c, d) = (c2, c2·c3) of every road is inside its view
        assert 0.0 < road.c2 < 400.0 and 0.0 <= road.c2 * road.c3 < 50.0, name
    # the θ views show the whole projection box: no estimate of the observer is ever clipped
    box = SwitchedAdaptiveParams()
    assert ranges["/theta_c"][0] <= box.theta_c_min and ranges["/theta_c"][1] >= box.theta_c_max
    assert ranges["/theta_d"] == (box.theta_d_min, box.theta_d_max)


def test_observers_valid_window():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    vx = np.array([1.0, 25.0, 25.0, 10.0, 3.0, 2.9, 1.9])
    got = observers_valid(t, vx, onset_s=0.2, stop_speed_mps=3.0, min_speed_mps=2.0)
    # frozen below 2 m/s (even before the onset); after the stop (from the onset, v_x < 3)
    np.testing.assert_array_equal(got, [False, True, True, True, True, False, False])
    # a run without a brake has no stop: only the freezing speed counts
    free = observers_valid(t, vx, onset_s=0.2, stop_speed_mps=3.0, braking=False)
    np.testing.assert_array_equal(free, vx >= SwitchedAdaptiveParams.min_speed_mps)


def test_observer_series_break_where_the_observers_are_not_valid(tmp_path):
    n = 300
    t = np.arange(n) * DT_S
    valid = np.ones(n)
    valid[100:120] = 0  # e.g. frozen
    valid[250:] = 0  # after the stop, to the end of the run
    est = 10.0 + np.sin(t)
    cols = {
        "xbs": est + 1.0,
        "xbs_switched_adaptive": est,
        "theta_c": est + 20.0,
        "switched_adaptive_true_z1": est - 1.0,
        OBSERVERS_VALID: valid,
    }
    with RerunSink("save", out_dir=tmp_path) as sink:
        for i in range(0, n, 60):
            sink.log_columns(t[i : i + 60], {k: v[i : i + 60] for k, v in cols.items()})
    rrd = read_rrd(tmp_path / "run.rrd")
    t_ns = np.arange(n, dtype=np.int64) * 1_000_000
    keep = valid > 0
    for key in ("xbs_switched_adaptive", "theta_c", "switched_adaptive_true_z1"):
        entity = SERIES[key].entity(key)
        got_t, got_v = rrd.scalars[entity]
        np.testing.assert_array_equal(got_t, t_ns[keep], err_msg=key)
        np.testing.assert_array_equal(got_v, cols[key][keep], err_msg=key)
        # a break at the first invalid sample of each run, so no line bridges the gap
        np.testing.assert_array_equal(rrd.gaps[entity], [t_ns[100], t_ns[250]], err_msg=key)
    # truth is not an observer: drawn everywhere; the validity column itself is not drawn
    np.testing.assert_array_equal(rrd.scalars["/xbs/xbs"][0], t_ns)
    assert "/xbs/xbs" not in rrd.gaps
    assert not any("observers_valid" in e for e in rrd.scalars)


def test_demo_recording_draws_no_estimate_after_the_stop(tmp_path, scenarios_dir):
    """The shipped demo stop, run in process and recorded: the observers' estimates are drawn
    exactly on the ecu.csv rows inside the braking window (truth.csv's v_x), with the values of
    ecu.csv, and their lines break where the stop ends."""
    import csv

    from hil_bench.cli.main import main

    out = tmp_path / "demo"
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out),
          "--rerun", "save", "--quiet"])  # fmt: skip
    truth = list(csv.DictReader((out / "truth.csv").open()))
    ecu = list(csv.DictReader((out / "ecu.csv").open()))
    t_ns = np.array([round(float(r["t_s"]) * 1e9) for r in truth])
    vx = np.array([float(r["vx_mps"]) for r in truth])
    t_s = np.array([float(r["t_s"]) for r in truth])
    braking = yaml.safe_load((out / "resolved_scenario.yaml").read_text())["braking"]
    after_stop = (t_s >= braking["start_s"]) & (vx < braking["stop_speed_mps"])
    inside = (vx >= SwitchedAdaptiveParams.min_speed_mps) & ~after_stop
    assert 0 < (~inside).sum() < len(inside)  # the run goes on a little past the stop
    rrd = read_rrd(out / "run.rrd")
    first_outside = t_ns[np.argmax(~inside)]
    for key in ("xbs_switched_adaptive", "xbs_augmented_state", "theta_c", "theta_d"):
        entity = SERIES[key].entity(key)
        got_t, got_v = rrd.scalars[entity]
        np.testing.assert_array_equal(got_t, t_ns[inside], err_msg=key)
        expected = np.array([float(r[key]) for r in ecu])[inside]
        np.testing.assert_array_equal(got_v, expected, err_msg=key)
        np.testing.assert_array_equal(rrd.gaps[entity], [first_outside], err_msg=key)
    # truth runs to the end
    assert len(rrd.scalars["/xbs/xbs"][0]) == len(truth)
