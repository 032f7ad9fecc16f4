"""``hil-bench bench startup``: every role starts in a fresh process and is reported; the plant's
process loads far fewer modules than the ECU's (it builds none of the ECU). No timing asserted."""

from __future__ import annotations

from hil_bench.bench.startup import ROLES, format_result, run_startup_bench


def test_every_role_is_measured_and_the_plant_loads_none_of_the_ecu():
    result = run_startup_bench(repeats=1)
    roles = result["roles"]
    assert set(roles) == set(ROLES)
    for r in roles.values():
        assert r["wall_s_median"] > 0 and r["cpu_s_median"] > 0
    assert roles["plant"]["modules"] < 0.7 * roles["ecu"]["modules"]
    text = format_result(result)
    assert all(role in text for role in ROLES) and "goal: every process ready in < 2 s" in text
