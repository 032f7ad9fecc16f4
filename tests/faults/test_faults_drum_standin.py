"""The momentum balance standing in for a drifting drum-speed sensor (issue 14).

Two independent references: the synthetic rig of ``test_faults_drum_momentum`` (built from the
balance itself, the drum speed in closed form), and a whole ABS stop whose v_x truth is read
back from the plant's ``truth.csv``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from faults_synthetic import PERIOD_S, TICK_S
from test_faults_drum_momentum import DRUM, DURATION_S, FAULT_S, drift, drum_mps, rig

from hil_bench.ecu.diagnostics import EcuDiagnostics
from hil_bench.faults.flags import FaultFlag as F
from hil_bench.faults.sensor_faults import SensorFaultInjector
from hil_bench.faults.spec import FaultSpec
from hil_bench.monitor.monitor import Monitor
from hil_bench.runner.assemble import Assembly, monitor_setup
from hil_bench.runner.inproc import run_inproc
from hil_bench.runner.run import prepare_run_folder
from hil_bench.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[2]


def synthetic(specs: list[FaultSpec]) -> dict[str, np.ndarray]:
    """The synthetic rig through the diagnostics: per step the time, the drum speed in closed
    form, the sample, the stand-in (NaN: not engaged) and DRUM_SPEED_DRIFT active."""
    r = rig()
    diag = EcuDiagnostics(r.teeth, TICK_S, PERIOD_S, DRUM)
    inj = SensorFaultInjector(specs, TICK_S, 3, teeth=r.teeth, control_period_s=PERIOD_S)
    rows = []
    for t, frame in r.frames(DURATION_S):
        frame = inj.apply(frame, t)
        d = diag.step(t, frame.edges, frame.pressure, frame.drum_speed)
        v = diag.model_drum_speed_mps
        rows.append(
            (
                t,
                drum_mps(t),
                frame.drum_speed.speed_mps,
                np.nan if v is None else v,
                bool(d.active_bits & F.DRUM_SPEED_DRIFT),
            )
        )
    cols = np.array(rows, dtype=float).T
    return dict(zip(("t", "truth", "sample", "standin", "flag"), cols, strict=True))


def test_synthetic_drift_the_stand_in_follows_the_balance():
    run = synthetic([drift(1.0)])
    engaged = ~np.isnan(run["standin"])
    assert engaged.any()
    onset = run["t"][engaged][0]
    assert FAULT_S < onset <= FAULT_S + 0.05  # engaged with the flag
    flagged = run["flag"] > 0
    assert flagged[np.argmax(engaged)]
    # the drift goes on to the end: engaged from the onset on, every period
    assert engaged[run["t"] >= onset].all()
    err = np.abs(run["standin"] - run["truth"])[engaged]
    drifted = np.abs(run["sample"] - run["truth"])[run["t"] >= FAULT_S + 0.3]
    # the pre-fault r holds to the noise of its L-mean and the encoder's 2 ms speed:
    # 4σ/√L + I/(R M_eq)·(2 e_edge/span + A k ω) ≈ 9 + 4 + 5 mm/s
    assert err.max() < 0.02
    assert np.sqrt(np.mean(err**2)) < 0.006
    assert drifted.min() > 0.25  # the sensor itself is 0.3–0.5 m/s off by then


def test_synthetic_healthy_rig_never_engages():
    run = synthetic([])
    assert not (run["flag"] > 0).any()
    assert np.isnan(run["standin"]).all()


def test_synthetic_drift_that_ends_hands_back_without_a_step():
    spec = FaultSpec(
        "sensor_drift", FAULT_S, FAULT_S + 0.2, {"sensor": "drum_speed", "rate_per_s": 1.0}
    )
    run = synthetic([spec])
    engaged = ~np.isnan(run["standin"])
    last = np.flatnonzero(engaged)[-1]
    assert run["t"][last] < DURATION_S - 0.05  # handed back before the end
    assert not run["flag"][last + 1 :].any()  # ... once the flag had cleared
    used = np.where(engaged, run["standin"], run["sample"])
    after = slice(last - 5, last + 30)
    # no step: the speed the ECU uses moves per period no more than the sample itself does
    # (the drum's own change and the noise, σ = 0.01 m/s) plus the offset's share of the
    # blend over L (stand-in − sample ≤ 0.02 m/s, over 20 periods)
    steps = np.abs(np.diff(used[after]))
    assert steps.max() <= np.abs(np.diff(run["sample"][after])).max() + 0.002
    assert np.abs(used[after] - run["truth"][after]).max() < 0.04


# -- a whole ABS stop ---------------------------------------------------------------------

DRIFT = {"kind": "sensor_drift", "start_s": 1.0, "end_s": 1.5, "sensor": "drum_speed"}


def stop(tmp_path: Path, faults: list[dict]) -> tuple[dict[str, np.ndarray], dict]:
    """The shipped dry-asphalt stop in fast mode; per ECU step its v_x (the drum filter's
    output), the sample it received and whether the stand-in was engaged, next to truth.csv."""
    scenario = load_scenario(
        REPO / "scenarios" / "abs_dry_asphalt.yaml",
        [f"faults={json.dumps(faults)}", "duration_s=1.8"],
    )
    prepare_run_folder(tmp_path, scenario)
    assembly = Assembly.from_scenario(scenario)
    ecu = assembly.ecu
    seen: dict[int, tuple[float, float, bool, bool]] = {}
    step = ecu.step

    def tapped(edges, pressure, drum, period_end, truth=None):  # records, changes nothing
        command, estimates = step(edges, pressure, drum, period_end, truth)
        sample = drum.speed_mps if drum is not None and drum.valid else np.nan
        standin = ecu.diagnostics.model_drum_speed_mps is not None
        drifting = bool(estimates.fault_flags & F.DRUM_SPEED_DRIFT)
        vx = ecu.drum_speed._last.vx_mps
        seen[round(estimates.t_s / PERIOD_S)] = (vx, sample, standin, drifting)
        return command, estimates

    ecu.step = tapped  # type: ignore[method-assign]
    monitor = Monitor(monitor_setup(scenario), None)
    summary = monitor.finish(tmp_path, run_inproc(assembly, monitor, None))
    with (tmp_path / "truth.csv").open() as f:
        truth = list(csv.DictReader(f))
    # truth.csv's rows are the periods with an ECU row, by their plant time
    rows = [
        (float(r["t_s"]), float(r["vx_mps"]), *seen[round(float(r["t_s"]) / PERIOD_S)])
        for r in truth
    ]
    cols = np.array(rows, dtype=float).T
    names = ("t", "truth", "vx", "sample", "standin", "raised")
    return dict(zip(names, cols, strict=True)), summary


@pytest.mark.parametrize("rate", [1.0, -1.0])
def test_stop_drum_drift_v_x_stays_with_truth(tmp_path, rate):
    run, summary = stop(tmp_path, [DRIFT | {"rate_per_s": rate}])
    engaged = run["standin"] > 0
    onset = run["t"][engaged][0]
    assert 1.0 < onset <= 1.05
    # engaged only after the flag was raised, and for the whole drift
    assert run["raised"][run["t"] <= onset].any()
    assert engaged[(run["t"] >= onset) & (run["t"] < 1.5)].all()
    # over the drift, once the drum filter's 40 ms window holds only the stand-in: the
    # stand-in's error (noise of the pre-fault r, the encoder's 2 ms speed under ABS
    # cycles, its lag) against the drifting measurement's 0.05–0.5 m/s
    window = (run["t"] >= onset + 0.045) & (run["t"] < 1.5)
    err = np.abs(run["vx"] - run["truth"])[window]
    sample_err = np.abs(run["sample"] - run["truth"])[window]
    assert err.max() < 0.015
    assert np.sqrt(np.mean(err**2)) < 0.006
    assert np.sqrt(np.mean(sample_err**2)) > 30 * np.sqrt(np.mean(err**2))
    # the drift's whole window, onset included: still within the drift of the 45 ms it took
    fault = (run["t"] >= 1.0) & (run["t"] < 1.5)
    assert np.abs(run["vx"] - run["truth"])[fault].max() < 0.05 + 0.01
    assert summary["stop"]["wheel_lock_s"] == 0.0


def test_stop_without_fault_never_engages(tmp_path):
    run, _ = stop(tmp_path, [])
    assert not (run["raised"] > 0).any()
    assert not (run["standin"] > 0).any()
    # and the ECU's v_x is then its filtered sample
    braking = run["t"] > 0.3
    assert np.abs(run["vx"] - run["truth"])[braking].max() < 0.02
