"""Numbers anywhere in a scenario: either one InputError, or a run that builds and steps.

Hypothesis sets one to three numeric keys of a shipped scenario (and the parameters of a fault
of every family) to values from the whole float range — huge, tiny, negative, integers past 64
bits — and loads the result as ``validate`` does (schema, parameter sets, construction of every
part). What is accepted must then build the run and step a few periods through plant, sensor
faults, links and ECU without any exception: validate's OK means run will not crash at start.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_bench.errors import InputError
from hil_bench.runner.assemble import Assembly, monitor_setup
from hil_bench.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[2]
BASE = load_scenario(REPO / "scenarios" / "abs_dry_asphalt.yaml").to_dict()
BASE["duration_s"] = 0.3
BASE["faults"] = [
    {"kind": "extra_edges", "start_s": 0.0, "end_s": 0.3, "rate_hz": 200.0},
    {"kind": "sensor_bias", "sensor": "pressure", "start_s": 0.0, "bias": 5.0},
    {"kind": "sensor_noise", "sensor": "drum_speed", "start_s": 0.0, "std": 0.1},
    {"kind": "frame_delay", "start_s": 0.0, "delay_s": 0.002, "jitter_s": 0.001},
    {"kind": "frame_burst_loss", "start_s": 0.0, "burst_frames": 2, "every_s": 0.05},
]


def _numeric_paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [prefix]
    out: list[tuple] = []
    if isinstance(value, dict):
        for k, v in value.items():
            out += _numeric_paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _numeric_paths(v, (*prefix, i))
    return out


PATHS = _numeric_paths(BASE)

numbers = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False),
    st.floats(min_value=-1e4, max_value=1e4, allow_nan=False),
    st.floats(min_value=-1e-3, max_value=1e-3, allow_nan=False),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.integers(min_value=0, max_value=10_000),
)
#: A factor on the key's shipped value: mostly valid scenarios, so that some build and step.
scales = st.floats(min_value=0.01, max_value=100.0).map(lambda f: ("scale", f))


def _get(data: dict, path: tuple) -> Any:
    node: Any = data
    for part in path:
        node = node[part]
    return node


def _set(data: dict, path: tuple, value: Any) -> None:
    node: Any = data
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


def _steps(scenario: Any, periods: int = 3) -> None:
    """A few periods of the inproc loop, with the links when link faults are present."""
    from hil_bench.monitor.monitor import Monitor
    from hil_bench.runner.inproc import run_inproc

    assembly = Assembly.from_scenario(scenario)
    assembly.n_steps = min(assembly.n_steps, periods)
    run_inproc(assembly, Monitor(monitor_setup(scenario), None))


@settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    changes=st.lists(st.tuples(st.sampled_from(PATHS), numbers | scales), min_size=1, max_size=3)
)
def _load_and_step(folder: Path, changes: list) -> None:
    data = copy.deepcopy(BASE)
    for path, value in changes:
        if isinstance(value, tuple):  # a factor on the value already there
            old = _get(data, path)
            value = type(old)(old * value[1]) if isinstance(old, int) else old * value[1]
        _set(data, path, value)
    file = folder / "fuzz.yaml"
    file.write_text(yaml.safe_dump(data), encoding="utf-8")
    try:
        scenario = load_scenario(file)
    except InputError as exc:
        assert exc.file == str(file)
        assert "\n" not in str(exc)
        OUTCOMES.append(False)
        return
    _steps(scenario)
    OUTCOMES.append(True)


OUTCOMES: list[bool] = []


def test_validate_ok_means_the_run_builds_and_steps(tmp_path: Path) -> None:
    OUTCOMES.clear()
    _load_and_step(tmp_path)
    # the examples both built and stepped scenarios and rejected some, or nothing was tested
    assert any(OUTCOMES) and not all(OUTCOMES), OUTCOMES
