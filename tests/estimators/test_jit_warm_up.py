"""Kernels load their machine code when a stepping process warms up, not before, and not after.

In a fresh process (numba's per-process state): building the parts of a run (what ``validate``,
the supervisor and the plant node do) loads no machine code; :func:`jit.warm_up` loads every
kernel that a stop then calls, so no period of a realtime loop loads any (a load takes
0.3–2 s). Also: :func:`jit.python` gives the kernel's bits.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hil_bench.estimators import jit

PROBE = """
import gc, json, sys
from numba.core.registry import CPUDispatcher
from hil_bench.estimators import jit
from hil_bench.runner.assemble import Assembly, monitor_setup
from hil_bench.runner.inproc import run_inproc
from hil_bench.monitor.monitor import Monitor
from hil_bench.scenario.load import load_scenario

def loaded():
    return sorted(f"{d.py_func.__module__}.{d.py_func.__name__}/{len(d.overloads)}"
                  for d in gc.get_objects() if isinstance(d, CPUDispatcher) and d.overloads)

scenario = load_scenario(sys.argv[1], sys.argv[2:])
assembly = Assembly.from_scenario(scenario)
monitor = Monitor(monitor_setup(scenario))
built = loaded()
jit.warm_up()
warm = loaded()
run_inproc(assembly, monitor)
print(json.dumps({"built": built, "warm": warm, "after_stop": loaded()}))
"""


@pytest.mark.skipif(not jit.jit_enabled(), reason="numba disabled (HIL_BENCH_JIT=0)")
@pytest.mark.parametrize(
    "scenario, overrides",
    [("abs_dry_asphalt.yaml", ["duration_s=1.0"]), ("faults_bad_day.yaml", [])],  # every check
)
def test_warm_up_loads_every_kernel_a_stop_calls_and_building_loads_none(
    scenario, overrides, scenarios_dir
):
    out = subprocess.run([sys.executable, "-c", PROBE, str(scenarios_dir / scenario), *overrides],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr
    found = json.loads(out.stdout.splitlines()[-1])
    assert found["built"] == []
    assert len(found["warm"]) >= 10  # fit window, model-aided filter, observers, diagnostics
    assert found["after_stop"] == found["warm"]  # no kernel, no new signature, loaded in a stop


def test_python_source_gives_the_kernels_bits():
    from hil_bench.ecu.diagnostics.brake_model import BrakeModel, brake_step
    from hil_bench.ecu.diagnostics.config import DiagnosticsConfig

    model = BrakeModel(DiagnosticsConfig(), 1e-3)
    compiled_s, plain_s, c = model._s.copy(), model._s.copy(), model._c
    commands = [np.nan, 20.0, 80.0, 80.0, 5.0, 150.0, 150.0, 0.0] * 10
    out_compiled = [brake_step(compiled_s, c, cmd) for cmd in commands]
    out_plain = [jit.python(brake_step)(plain_s, c, cmd) for cmd in commands]
    np.testing.assert_array_equal(out_plain, out_compiled)
    np.testing.assert_array_equal(plain_s, compiled_s)
    assert jit.python(brake_step) is jit.python(brake_step)  # made once
