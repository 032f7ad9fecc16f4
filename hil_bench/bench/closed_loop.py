"""The closed loop over the links, against the machine's own floor, measured in one run.

- floors, measured right before *and* right after each realtime run, for as many periods as
  the stop: a bare loop that sleeps to each 1 ms deadline (``sleep``), and one on the plant's
  pacing clock (sleep to 200 µs before the deadline, then spin: ``spin``) — what any process
  here can do at that moment;
- realtime: the default ABS stop over each link with plant, ECU and monitor as processes:
  the plant's loop lateness and deadline misses, the ECU's event age, the command round
  trip, the ECU's compute time, and each process's CPU in cores over the stop
  (``time.process_time``, i.e. utime + stime of ``/proc/<pid>/stat``, over the stop's wall time);
- lockstep: the same stop over each link as fast as the handshake allows (real-time factor),
  and where each period's wall time goes, hop by hop (:mod:`hil_bench.runner.hop_trace`).

The VM pauses for 1–5 ms a few times per 10 s whatever runs, so the figures are compared as
ratios to the floor of the same run, not as absolute numbers (DESIGN §9).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from hil_bench.runner.pacing import PeriodClock, percentiles_ms

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "abs_dry_asphalt.yaml"


def bare_loop_floor(periods: int, period_s: float = 1e-3) -> dict[str, Any]:
    """Lateness of an empty loop on the same pacing clock as the plant (sleep, then spin)."""
    clock = PeriodClock(period_s)
    for k in range(periods):
        clock.wait_until(k + 1)
    return {
        "loop_lateness_ms": percentiles_ms(clock.lateness_ns),
        "deadline_misses": clock.misses(),
    }


def sleeping_loop_floor(periods: int, period_s: float = 1e-3) -> dict[str, Any]:
    """Lateness of an empty loop that sleeps to each deadline (no spin): the scheduler's own."""
    period_ns = round(period_s * 1e9)
    t0 = time.monotonic_ns()
    late = []
    for k in range(1, periods + 1):
        target = t0 + k * period_ns
        if (left := target - time.monotonic_ns()) > 0:
            time.sleep(left * 1e-9)
        late.append(time.monotonic_ns() - target)
    return {
        "loop_lateness_ms": percentiles_ms(late),
        "deadline_misses": sum(1 for x in late if x > period_ns),
    }


def floors(periods: int) -> dict[str, Any]:
    """The bare loops at normal priority, and the sleeping one at the realtime plant's own
    scheduling (``sleep_fifo``: SCHED_FIFO at the default ``transport.priority``, no spin; only
    where the machine grants it) — the floor to compare a realtime run against."""
    from hil_bench.runner import node_process

    result = {"sleep": sleeping_loop_floor(periods), "spin": bare_loop_floor(periods)}
    with node_process.realtime_thread() as granted:
        if granted:
            result["sleep_fifo"] = sleeping_loop_floor(periods)
    return result


def _run(transport: str, mode: str, out: Path) -> dict[str, Any]:
    from hil_bench.runner.hop_trace import hop_table
    from hil_bench.runner.run import run_scenario
    from hil_bench.scenario.load import load_scenario

    scenario = load_scenario(SCENARIO, [f"transport.kind={transport}", f"transport.mode={mode}"])
    run_dir = out / f"{transport}-{mode}"
    summary = run_scenario(scenario, run_dir, show_progress=False)
    t = summary["timing"]
    return {
        "hops": hop_table(run_dir) if mode == "lockstep" else None,
        "transport": transport,
        "mode": mode,
        "steps": summary["steps"],
        "efficiency": summary["stop"]["efficiency"],
        "realtime_factor": t["realtime_factor"],
        "loop_lateness_ms": t["loop_lateness_ms"],
        "deadline_misses": t["deadline_misses"],
        "event_latency_ms": t["event_latency_ms"],
        "command_round_trip_ms": t.get("command_round_trip_ms"),
        "ecu_compute_ms": t.get("ecu_compute_ms"),
        "lost": summary["transport"]["lost"],
        "bus_load": summary["transport"]["bus_load"],
        "cpu_cores": t.get("cpu_cores"),
        "observation": summary.get("observation", {}),
    }


def run_closed_loop_bench(out_dir: Path | None = None) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = out_dir or Path(tmp)
        runs = []
        periods = 2600  # about the default stop's length; the floors then match it
        for transport in ("zenoh", "can"):
            before = floors(periods)
            realtime = _run(transport, "realtime", out)
            realtime["floor_before"], realtime["floor_after"] = before, floors(realtime["steps"])
            runs += [realtime, _run(transport, "lockstep", out)]
    return {"floor": runs[0]["floor_before"], "runs": runs}


def _p(stat: dict[str, Any] | None, key: str) -> str:
    value = (stat or {}).get(key)
    return "-" if value is None else f"{value:.3f}"


def _floor_line(name: str, floor: dict[str, Any]) -> str:
    fl = floor["loop_lateness_ms"]
    return (
        f"  {name:<13} lateness p50 {_p(fl, 'p50')} p99 {_p(fl, 'p99')} max {_p(fl, 'max')} ms, "
        f"misses {floor['deadline_misses']}"
    )


def format_closed_loop(result: dict[str, Any]) -> str:
    lines = [
        f"{'link':<7}{'mode':<10}{'rtf':>6}{'late p50':>9}{'p99':>8}{'x sleep':>8}{'x spin':>7}"
        f"{'misses':>7}{'age p50':>8}{'p99':>8}{'rtt p50':>8}{'p99':>8}{'ecu p50':>8}{'lost':>5}"
        f"{'eff':>6}  cpu plant/ecu/monitor",
    ]
    floors_text = []
    for r in result["runs"]:
        late = r["loop_lateness_ms"] or {}
        ratios = []
        for kind in ("sleep", "spin"):
            ref = [
                r[f"floor_{when}"][kind]["loop_lateness_ms"]["p99"]
                for when in ("before", "after")
                if f"floor_{when}" in r
            ]
            ref_p99 = max((x for x in ref if x), default=None)  # the kinder of the two floors
            # a spinning loop's p99 can round to 0: no ratio against a floor under 1 µs
            usable = ref_p99 is not None and ref_p99 >= 1e-3
            ratios.append(late["p99"] / ref_p99 if late.get("p99") and usable else None)
        cpu = r.get("cpu_cores") or {}
        cpu_text = "/".join(
            "-" if cpu.get(n) is None else f"{cpu[n]:.2f}" for n in ("plant", "ecu", "monitor")
        )
        lines.append(
            f"{r['transport']:<7}{r['mode']:<10}{r['realtime_factor'] or 0:>6.2f}"
            f"{_p(late, 'p50'):>9}{_p(late, 'p99'):>8}"
            + "".join(
                f"{'-' if x is None else f'{x:.1f}':>{w}}"
                for x, w in zip(ratios, (8, 7), strict=True)
            )
            + f"{r['deadline_misses'] if r['deadline_misses'] is not None else '-':>7}"
            f"{_p(r['event_latency_ms'], 'p50'):>8}{_p(r['event_latency_ms'], 'p99'):>8}"
            f"{_p(r['command_round_trip_ms'], 'p50'):>8}{_p(r['command_round_trip_ms'], 'p99'):>8}"
            f"{_p(r['ecu_compute_ms'], 'p50'):>8}{r['lost']:>5}"
            f"{r['efficiency'] if r['efficiency'] is None else round(r['efficiency'], 3)!s:>6}"
            f"  {cpu_text}"
        )
        for when in ("before", "after"):
            if f"floor_{when}" in r:
                floors_text.append(f"{r['transport']} realtime, bare loops {when}:")
                for kind, floor in r[f"floor_{when}"].items():
                    floors_text.append(_floor_line(kind, floor))
    hops_text = []
    for r in result["runs"]:
        if r.get("hops"):
            hops_text.append(f"{r['transport']} lockstep, one period hop by hop (µs):")
            hops_text.append(f"  {'hop':<46}{'p50':>8}{'p99':>8}{'mean':>8}")
            for h in r["hops"]:
                hops_text.append(
                    f"  {h['hop']:<46}{h['p50_us']:>8.1f}{h['p99_us']:>8.1f}{h['mean_us']:>8.1f}"
                )
    return "\n".join(lines + floors_text + hops_text)
