"""``hil-bench bench security`` runs the node path it reports on (no timing is asserted)."""

from __future__ import annotations

import math

from hil_bench.bench.security import format_result, run_security_bench


def test_the_bench_times_the_node_path_with_every_command_received():
    result = run_security_bench(repeats=1)  # raises if a command was lost or rejected
    for key in ("us_per_period", "us_node_per_period", "us_node_per_period_cpu"):
        assert math.isfinite(result[key])
    assert result["us_node_ecu_send_secured_cpu"] > 0 and result["us_node_plant_recv_secured"] > 0
    assert "node path per period" in format_result(result)
