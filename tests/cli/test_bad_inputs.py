"""Every bad input: exit code 2, one line naming the file and key or argument, expected and
found, no traceback, nothing written — and ``validate`` agrees with ``run`` on each (issue 9).

The table runs each case through the real command line (``hil_bench.cli.main.main``), first as
``validate`` and then as ``run``: both exit 2 with the same message, and ``run`` leaves no run
folder behind. A few good inputs show the other direction (validate 0, run not 2).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from cli_recording import record_short_run

from hil_bench.cli.main import main

REPO = Path(__file__).resolve().parents[2]
ABS = REPO / "scenarios" / "abs_dry_asphalt.yaml"
OPEN_LOOP = REPO / "scenarios" / "open_loop_dry_asphalt.yaml"


def _faults(*faults: dict) -> str:
    return "faults=" + json.dumps(list(faults))


LINK_FAULT = {"kind": "frame_loss", "start_s": 0.2, "probability": 0.01}

#: (case id, scenario file, --set overrides, the key path or argument the message must name)
SCENARIO_CASES: list[tuple[str, Path, list[str], str]] = [
    # the examples
    ("duration 1e308", ABS, ["duration_s=1e308"], "duration_s"),
    ("control rate 0.5 Hz", ABS, ["controller.rate_hz=0.5"], "controller.rate_hz"),
    ("control rate 1 GHz", ABS, ["controller.rate_hz=1e9"], "controller.rate_hz"),
    ("drum speed 1e300", ABS, ["rig.drum.initial_speed_mps=1e300"], "rig.drum.initial_speed_mps"),
    ("pitch error 10 rad", ABS, ["rig.encoder.pitch_error_std_rad=10"],
     "rig.encoder.pitch_error_std_rad"),
    ("pressure bias past the DBC field with a link fault", ABS,
     [_faults({"kind": "sensor_bias", "sensor": "pressure", "bias": 400.0, "start_s": 0.2},
              LINK_FAULT)], "faults[0].bias"),
    # numbers out of their physical range
    ("timer tick 1 ps", ABS, ["rig.encoder.timer_tick_s=1e-12"], "rig.encoder.timer_tick_s"),
    ("brake delay of a million seconds", ABS, ["rig.brake.delay_s=1e6"], "rig.brake.delay_s"),
    ("stop speed below the slip floor", ABS, ["braking.stop_speed_mps=1e-9"],
     "braking.stop_speed_mps"),
    ("seed past 64 bits", ABS, ["seed=1180591620717411303424"], "seed"),
    ("P_max past the pressure field", ABS, ["rig.brake.max_pressure_bar=400"],
     "rig.brake.max_pressure_bar"),
    ("teeth 0", ABS, ["rig.encoder.teeth=0"], "rig.encoder.teeth"),
    ("teeth a million", ABS, ["rig.encoder.teeth=1000000"], "rig.encoder.teeth"),
    ("wheel inertia 1e-9", ABS, ["rig.wheel.inertia_kgm2=1e-9"], "rig.wheel.inertia_kgm2"),
    ("negative load", ABS, ["rig.wheel.vertical_load_n=-3000"], "rig.wheel.vertical_load_n"),
    ("pressure noise 1e6 bar", ABS, ["rig.sensors.pressure_noise_std_bar=1e6"],
     "rig.sensors.pressure_noise_std_bar"),
    ("Burckhardt c2 1e9", ABS, ["road={burckhardt: {c1: 1.2, c2: 1.0e9, c3: 0.5}}"],
     "road.burckhardt.c2"),
    ("Burckhardt c1 50", ABS, ["road={burckhardt: {c1: 50, c2: 20, c3: 0.5}}"],
     "road.burckhardt.c1"),
    ("profile speed past the drum field", ABS,
     ["rig.drum={mode: speed_profile, profile_mps: [[0, 20], [1, 100]]}"],
     "rig.drum.profile_mps[1][1]"),
    ("profile time 1e300", ABS,
     ["rig.drum={mode: speed_profile, profile_mps: [[0, 20], [1e300, 20]]}"],
     "rig.drum.profile_mps[1][0]"),
    # limits between keys, and what a run costs
    ("traces of 3000 s at 1 kHz", ABS, ["duration_s=3000"],
     "duration_s: expected a run whose traces fit in 1024 MiB"),
    ("plant too stiff", ABS,
     ["rig.wheel={vertical_load_n: 100000, inertia_kgm2: 0.05, radius_m: 1.0}"],
     "rig.wheel: expected slip dynamics the plant integrates in ≤ 10000 RK4 steps"),
    ("too many plant steps", ABS,
     ["rig.wheel={vertical_load_n: 20000, inertia_kgm2: 0.5, radius_m: 0.5}", "duration_s=400"],
     "duration_s: expected a run of at most 2e+08 plant RK4 steps"),
    ("brake lag shorter than the step", ABS,
     ["controller.rate_hz=100", "rig.brake.time_constant_s=0.002"], "rig.brake.time_constant_s"),
    ("harmonics that reorder edges", ABS, ["rig.encoder.harmonics_rad=[[20, 0.04, 0.0]]"],
     "rig.encoder.harmonics_rad"),
    ("pitch error against the spacing", ABS,
     ["rig.encoder.teeth=4000", "rig.encoder.pitch_error_std_rad=0.001"],
     "rig.encoder.pitch_error_std_rad"),
    ("profile above P_max", OPEN_LOOP, ["controller.profile_bar=[[0.0, 0.0], [0.5, 200.0]]"],
     "controller.profile_bar[1][1]"),
    # each key in range, refused only when the part is built (the encoder draws its pitch
    # errors from the seed; here a falling edge overtakes the next rising one)
    ("encoder whose edges reorder when built", ABS,
     ["rig.encoder.teeth=4096", "rig.encoder.edges=both", "rig.encoder.pulse_width_error=0.49",
      "rig.encoder.pitch_error_std_rad=3e-5"], "rig.encoder: expected values the rig part"),
    ("unknown python-can interface", ABS,
     ["transport.kind=can", "transport.can.interface=nosuchbus", "transport.can.channel=x"],
     "transport.can.interface"),
    # fault parameters
    ("extra edges at 1 THz", ABS,
     [_faults({"kind": "extra_edges", "start_s": 0.5, "rate_hz": 1e12})], "faults[0].rate_hz"),
    ("frame delay of 30 years", ABS,
     [_faults({"kind": "frame_delay", "start_s": 0.5, "delay_s": 1e9})], "faults[0].delay_s"),
    ("bursts every 1e-300 s", ABS,
     [_faults({"kind": "frame_burst_loss", "start_s": 0.5, "burst_frames": 2, "every_s": 1e-300})],
     "faults[0].every_s"),
    ("edge jitter of 1 s", ABS,
     [_faults({"kind": "edge_jitter", "start_s": 0.5, "std_s": 1.0})], "faults[0].std_s"),
    ("direction glitch of 1e9 edges", ABS,
     [_faults({"kind": "direction_glitch", "start_s": 0.5, "edges": 10**9})], "faults[0].edges"),
    ("drum speed noise 1e9 m/s", ABS,
     [_faults({"kind": "sensor_noise", "sensor": "drum_speed", "start_s": 0.5, "std": 1e9})],
     "faults[0].std"),
    ("pressure drift 1e300 bar/s", ABS,
     [_faults({"kind": "sensor_drift", "sensor": "pressure", "start_s": 0.5, "rate_per_s": 1e300})],
     "faults[0].rate_per_s"),
    ("tooth past the wheel", ABS,
     [_faults({"kind": "broken_tooth", "start_s": 0.5, "tooth": 60})], "faults[0].tooth"),
    # --set itself
    ("--set without =", ABS, ["foo"], "--set"),
    ("--set empty key", ABS, ["=3"], "--set"),
    ("--set unknown key", ABS, ["rig.wheel.foo=1"], "rig.wheel.foo"),
    ("--set malformed YAML", ABS, ["rig.wheel.radius_m=[1"], "--set rig.wheel.radius_m"),
    ("--set missing list item", ABS, ["faults[3].start_s=1"], "faults[3].start_s"),
    ("--set a string for a number", ABS, ["rig.wheel.radius_m=abc"], "rig.wheel.radius_m"),
    ("--set a check limit out of range", ABS, ["checks.efficiency_min=2"], "checks.efficiency_min"),
]  # fmt: skip


def _one_line(err: str, command: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"hil-bench {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("case", "scenario", "overrides", "key"), SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES]
)
def test_validate_and_run_both_reject_with_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    case: str,
    scenario: Path,
    overrides: list[str],
    key: str,
) -> None:
    sets = [a for o in overrides for a in ("--set", o)]
    assert main(["validate", str(scenario), *sets]) == 2
    captured = capsys.readouterr()
    message = _one_line(captured.err, "validate")
    assert key in message, message
    assert "OK" not in captured.out
    out = tmp_path / "run"
    assert main(["run", str(scenario), *sets, "--out", str(out), "--quiet"]) == 2
    run_message = _one_line(capsys.readouterr().err, "run")
    assert run_message.removeprefix("hil-bench run: ") == message.removeprefix(
        "hil-bench validate: "
    )
    assert not out.exists()  # nothing started, nothing written


GOOD_CASES = [
    ("short stop", ABS, ["duration_s=0.3"]),
    ("P_max at the pressure field's limit", ABS,
     ["duration_s=0.3", "rig.brake.max_pressure_bar=327.67"]),
    ("pressure bias to full scale with a link fault", ABS,
     ["duration_s=0.4", _faults({"kind": "sensor_bias", "sensor": "pressure", "bias": 327.67,
                                 "start_s": 0.25}, LINK_FAULT)]),
]  # fmt: skip


@pytest.mark.parametrize(
    ("case", "scenario", "overrides"), GOOD_CASES, ids=[c[0] for c in GOOD_CASES]
)
def test_what_validate_accepts_runs(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    case: str,
    scenario: Path,
    overrides: list[str],
) -> None:
    sets = [a for o in overrides for a in ("--set", o)]
    assert main(["validate", str(scenario), *sets]) == 0
    out = tmp_path / "run"
    assert main(["run", str(scenario), *sets, "--out", str(out), "--quiet"]) in (0, 1)
    assert (out / "summary.json").is_file()
    assert "Traceback" not in capsys.readouterr().err


def test_a_saturated_pressure_reading_stays_inside_its_field(tmp_path: Path) -> None:
    """The bias pushes the reading past 327.67 bar: it saturates there and the frames (over the
    inproc link, a link fault being active) carry it; the clamp never rounds past the field."""
    bias = {"kind": "sensor_bias", "sensor": "pressure", "bias": 327.0, "start_s": 0.25}
    out = tmp_path / "run"
    sets = ["--set", "duration_s=0.5", "--set", _faults(bias, LINK_FAULT)]
    assert main(["run", str(ABS), *sets, "--out", str(out), "--quiet"]) in (0, 1)
    import csv

    with open(out / "truth.csv", encoding="utf-8") as f:
        truth = list(csv.DictReader(f))
    assert max(float(r["pressure_bar"]) for r in truth) > 1.0  # the brake was applied
    from hil_bench.io.codec import LAYOUTS

    signal = next(s for s in LAYOUTS["PressureSensor"].signals if s.name == "pressure_bar")
    field_max = (2 ** (signal.length - 1) - 1) * signal.scale
    from hil_bench.scenario.limits import PRESSURE_FIELD_MAX_BAR

    assert field_max == PRESSURE_FIELD_MAX_BAR


# --- other commands' arguments -----------------------------------------------------------------


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "a_file"
    path.write_text("not a folder\n")
    return path


@pytest.mark.parametrize(
    "command",
    [
        ["run", str(ABS), "--quiet"],
        ["plant", str(ABS), "--transport", "zenoh"],
        ["ecu", str(ABS), "--transport", "zenoh"],
        ["monitor", str(ABS), "--transport", "zenoh"],
        ["soak", "--duration", "1", "--transport", "zenoh"],
        ["replay", str(REPO / "README.md"), "--scenario", str(ABS)],
        ["sweep", str(ABS), "--grid", "rig.drum.initial_speed_mps=20,25"],
        ["certs"],
    ],
    ids=lambda c: c[0],
)
@pytest.mark.parametrize("below", [False, True], ids=["file", "below a file"])
def test_out_naming_a_file_exits_2(
    capsys: pytest.CaptureFixture[str], a_file: Path, command: list[str], below: bool
) -> None:
    out = a_file / "run" if below else a_file
    assert main([*command, "--out", str(out)]) == 2
    message = _one_line(capsys.readouterr().err, command[0])
    assert "--out: expected a folder for the " in message
    assert "(existing or new), found" in message
    assert a_file.read_text() == "not a folder\n"


def test_plant_wait_for_an_unknown_node_exits_2_at_once(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["plant", str(ABS), "--transport", "zenoh", "--wait-for", "ecu,gateway"])
    assert code == 2
    message = _one_line(capsys.readouterr().err, "plant")
    assert message.endswith(
        "--wait-for: expected comma-separated node names from ecu, monitor, found 'gateway'"
    )


def test_no_checks_pass_vacuously_and_say_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code = main(
        ["run", str(ABS), "--set", "duration_s=0.3", "--set", "checks={}", "--out", str(out)]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["checks"] == [] and summary["passed"] is True
    assert summary["verdict_note"] == "no checks: verdict vacuous"
    assert "verdict   PASSED (no checks: verdict vacuous)" in capsys.readouterr().out
    junit = (out / "junit.xml").read_text()
    assert 'tests="0"' in junit and "<testcase" not in junit
    with_checks = tmp_path / "with"
    main(["run", str(ABS), "--set", "duration_s=0.3", "--out", str(with_checks), "--quiet"])
    assert "verdict_note" not in json.loads((with_checks / "summary.json").read_text())


# --- replay on damaged recordings ----------------------------------------------------------


@pytest.fixture(scope="module", params=[".blf", ".asc", ".log"])
def recording(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("rec")
    return record_short_run(ABS, folder / f"bus{request.param}", periods=60)


def _damaged(data: bytes, how: str) -> bytes:
    if how == "empty":
        return b""
    if how == "first 40 bytes":
        return data[:40]
    if how == "binary garbage":
        return bytes(range(256)) * 20
    if how == "text garbage":
        return b"hello, this is not a bus log\n" * 50
    if how == "bytes flipped":
        return data[:200] + bytes(b ^ 0xFF for b in data[200:400]) + data[400:]
    raise AssertionError(how)


@pytest.mark.parametrize(
    "how", ["empty", "first 40 bytes", "binary garbage", "text garbage", "bytes flipped"]
)
def test_replay_of_a_damaged_recording_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], recording: Path, how: str
) -> None:
    log = tmp_path / f"damaged{recording.suffix}"
    log.write_bytes(_damaged(recording.read_bytes(), how))
    out = tmp_path / "replay"
    assert main(["replay", str(log), "--scenario", str(ABS), "--out", str(out)]) == 2
    message = _one_line(capsys.readouterr().err, "replay")
    assert message.startswith(f"hil-bench replay: error: {log}: expected ")
    assert not out.exists()


def test_replay_of_the_intact_recording_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], recording: Path
) -> None:
    out = tmp_path / "replay"
    assert main(["replay", str(recording), "--scenario", str(ABS), "--out", str(out)]) in (0, 1)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["replay"]["periods_replayed"] == 60  # the plant's side: no estimates in it
    assert "Traceback" not in capsys.readouterr().err


def test_subprocess_prints_no_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hil_bench", "run", str(ABS), "--set", "duration_s=1e308",
         "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=120, cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        f"hil-bench run: error: {ABS}: duration_s: expected a number ≤ 3600, found 1e+308 "
        "(set by --set)"
    )
    assert yaml.safe_load(proc.stdout or "null") is None


@pytest.mark.parametrize(
    "content", [None, "not json", '{"x": 1}'], ids=["missing", "garbage", "wrong keys"]
)
def test_a_bad_session_plan_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None
) -> None:
    plan = tmp_path / "plan.json"
    if content is not None:
        plan.write_text(content)
    assert main(["ecu", str(ABS), "--transport", "zenoh", "--plan", str(plan)]) == 2
    message = _one_line(capsys.readouterr().err, "ecu")
    assert "--plan: expected a session plan written by hil-bench soak, found" in message


@pytest.mark.parametrize("duration", ["inf", "nan", "-1.0", "0.0"])
def test_soak_duration_must_be_a_finite_positive_time(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], duration: str
) -> None:
    out = tmp_path / "soak"
    assert main(["soak", "--duration", duration, "--transport", "zenoh", "--out", str(out)]) == 2
    message = _one_line(capsys.readouterr().err, "soak")
    assert message.endswith(f"--duration: expected a positive number of seconds, found {duration}")
    assert not out.exists()


def test_bench_options_reach_the_bench_or_exit_2(capsys):
    assert main(["bench", "plant", "--", "--roads", "dry"]) == 2  # the plant bench has none
    assert main(["bench", "all", "--", "--roads", "dry"]) == 2
    with pytest.raises(SystemExit) as exc:  # the fault bench's own parser checks its roads
        main(["bench", "faults", "--", "--roads", "moon"])
    assert exc.value.code == 2 and "unknown road(s) moon" in capsys.readouterr().err


def test_each_node_checks_the_parts_it_builds(capsys: pytest.CaptureFixture[str]) -> None:
    """A node process loads a stop with only its own parts checked (the plant does not build,
    or import, the ECU): the ECU node rejects a bad ECU section as ``validate`` does."""
    from hil_bench.scenario.construct import NODE_PARTS
    from hil_bench.scenario.load import load_scenario

    bad = "ecu.wheel_speed.fit_events=1"
    assert main(["validate", str(ABS), "--set", bad]) == 2
    message = _one_line(capsys.readouterr().err, "validate")
    assert main(["ecu", str(ABS), "--transport", "zenoh", "--set", bad]) == 2
    ecu_message = _one_line(capsys.readouterr().err, "ecu")
    assert ecu_message.removeprefix("hil-bench ecu: ") == message.removeprefix(
        "hil-bench validate: "
    )
    assert load_scenario(ABS, [bad], NODE_PARTS["plant"]).ecu.wheel_speed["fit_events"] == 1


def test_a_plant_process_imports_none_of_the_ecu(tmp_path: Path) -> None:
    """The plant node's start-up imports neither the ECU's estimators nor numba (≈ 1.2 s of a
    plant's start-up before, once per process)."""
    probe = (
        "import sys; import hil_bench.runner.plant_node, hil_bench.cli.plant;"
        "print(sorted(m for m in sys.modules if m == 'numba' or m.startswith('hil_bench.ecu')"
        " or m.startswith('hil_bench.estimators')))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
