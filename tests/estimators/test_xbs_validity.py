"""Where the switched adaptive observer is weak (issue 11.3): θ̂ frozen and estimates flagged
outside the valid range (low speed, sparse edges), the edge period the ECU feeds it, and θ̂
over the mid-stop window in summary.json."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil_bench.estimators.augmented_state import AugmentedStateObserver, AugmentedStateParams
from hil_bench.estimators.switched_adaptive import (
    SwitchedAdaptiveObserver,
    SwitchedAdaptiveParams,
)
from hil_bench.estimators.xbs_model import EdgePeriod, XbsRig
from hil_bench.messages import EncoderEdge
from hil_bench.monitor.metrics import mid_stop_window, window_mean

RIG = XbsRig.from_bar(0.30, 1.2, 3000.0, 20.0)
DT = 1e-3


def cycle(k: int) -> tuple[float, float]:
    """(z1, u) of an exciting ABS-like cycle at step k."""
    t = k * DT
    return 25.0 * math.sin(2 * math.pi * 6 * t), 3e6 * math.cos(2 * math.pi * 6 * t)


def test_defaults_freeze_below_6_mps_and_beyond_5_ms_edges() -> None:
    p = SwitchedAdaptiveParams()
    assert (p.valid_min_speed_mps, p.valid_max_edge_interval_s) == (6.0, 5.0e-3)
    assert AugmentedStateParams().valid_min_speed_mps == 6.0
    with pytest.raises(ValueError, match="valid_min_speed_mps"):
        SwitchedAdaptiveParams(valid_min_speed_mps=-1.0)
    with pytest.raises(ValueError, match="valid_max_edge_interval_s"):
        SwitchedAdaptiveParams(valid_max_edge_interval_s=0.0)


@pytest.mark.parametrize(
    ("vx", "edge_s", "adapts"),
    [
        (20.0, None, True),  # no edge period given: today's behaviour, v_x alone decides
        (20.0, 2e-3, True),
        (20.0, 6e-3, False),  # sparse edges
        (5.0, None, False),  # below the valid speed (but above min_speed_mps: it integrates)
        (5.0, 2e-3, False),
    ],
)
def test_theta_adapts_only_inside_the_valid_range(vx, edge_s, adapts) -> None:
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    theta0 = (obs.last.theta_c, obs.last.theta_d)
    w_before = obs.w_hat
    for k in range(1, 200):
        z1, u = cycle(k)
        est = obs.step(z1, u, vx, DT, edge_interval_s=edge_s)
        assert not est.frozen  # the state integrates in every case
        assert est.valid == (adapts and k > 1)  # not on the first step after the reset
        assert est.adapting == adapts
    moved = (est.theta_c, est.theta_d) != theta0
    assert moved == adapts
    assert obs.w_hat != w_before


def test_frozen_adaptation_integrates_like_the_baseline_at_that_theta() -> None:
    """With θ̂ held (Γ(t) = 0 in (3a) and (3b)) the adaptive observer's ŵ is the augmented-state
    observer's with θ_nom = θ̂, bit for bit (Υ still runs, but does not act on ŵ)."""

    class Road:
        c1, c2, c3 = 1.0, 20.0, 0.4  # θ = (20, 8) exactly

    aug = AugmentedStateObserver(AugmentedStateParams(nominal_road=Road()), RIG)
    sa = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(theta0_c=20.0, theta0_d=8.0), RIG)
    for k in range(1, 400):
        z1, u = cycle(k)
        vx = 25.0 - 0.05 * k
        a, s = aug.step(z1, u, vx, DT, -0.05, -9.0, 7e-3), sa.step(z1, u, vx, DT, -0.05, -9.0, 7e-3)
        assert (s.xbs_hat, s.theta_c, s.theta_d) == (a.xbs_hat, 20.0, 8.0)
    assert sa.upsilon != ((0.0, 0.0), (0.0, 0.0))


def test_below_min_speed_the_state_holds_and_the_estimate_is_not_valid() -> None:
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    for k in range(1, 50):
        obs.step(*cycle(k), 20.0, DT)
    held = obs.last
    assert held.valid
    est = obs.step(*cycle(50), 1.5, DT)
    assert est.frozen and not est.valid and not est.adapting
    assert (est.xbs_hat, est.theta_c) == (held.xbs_hat, held.theta_c)
    assert obs.psi == ((0.0, 0.0), (0.0, 0.0))  # no excitation counted while held


def test_a_restart_is_flagged_not_valid() -> None:
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    for k in range(1, 20):
        obs.step(*cycle(k), 20.0, DT)
    est = obs.step(1e300, 0.0, 20.0, DT)  # overflows inside the kernel
    assert obs.restarts >= 1 and not est.valid
    k = 21
    while True:  # the restart starts from the (absurd) measurement: it may restart again
        n = obs.restarts
        est = obs.step(*cycle(k), 20.0, DT)
        k += 1
        if obs.restarts == n:
            break
        assert not est.valid
    assert not est.valid  # the first integrated step after the last restart
    assert obs.step(*cycle(k), 20.0, DT).valid


def edges(*ticks: int) -> tuple[EncoderEdge, ...]:
    return tuple(EncoderEdge(t_ticks=t % (1 << 32), count=i) for i, t in enumerate(ticks))


def test_edge_period_is_the_larger_of_the_last_interval_and_the_time_since() -> None:
    ep = EdgePeriod(1e-6)
    assert ep.step((), 1000) == math.inf  # no edge yet
    assert ep.step(edges(1500), 2000) == math.inf  # one edge: no interval yet
    assert ep.step(edges(2400, 2800), 3000) == pytest.approx(400e-6)  # interval 400 µs
    assert ep.step((), 4000) == pytest.approx(1200e-6)  # no edge: time since the last grows
    assert ep.step(edges(4100), 5000) == pytest.approx(1300e-6)  # 4100 − 2800
    ep.reset()
    assert ep.step((), 6000) == math.inf


def test_edge_period_across_the_timer_wrap() -> None:
    ep = EdgePeriod(1e-6, timer_bits=32)
    wrap = 1 << 32
    ep.step(edges(wrap - 300), wrap - 200)
    assert ep.step(edges(wrap + 200), wrap + 700) == pytest.approx(500e-6)


def test_mid_stop_window_is_the_middle_half_of_braking() -> None:
    t = np.arange(0, 3.0, 1e-3)
    vx = np.where(t < 0.2, 25.0, np.maximum(25.0 - 10.0 * (t - 0.2), 0.0))
    # braking from 0.2 s; v_x < 3 m/s from t = 2.4 s on: the last braking sample is 2.4 − dt
    lo, hi = mid_stop_window(t, vx, onset_s=0.2, stop_speed_mps=3.0)
    t1 = t[np.nonzero(vx < 3.0)[0][0] - 1]
    assert (lo, hi) == pytest.approx((0.2 + (t1 - 0.2) / 4, 0.2 + 3 * (t1 - 0.2) / 4))
    theta = np.where(t < 1.0, 40.0, 24.0)
    assert window_mean(t, theta, (1.0, 1.5)) == 24.0
    inside = (t >= lo) & (t <= hi)
    assert window_mean(t, theta, (lo, hi)) == pytest.approx(theta[inside].mean())
    assert mid_stop_window(t, np.full_like(t, 2.0), onset_s=0.2, stop_speed_mps=3.0) is None
    assert window_mean(t, np.full_like(t, np.nan), (lo, hi)) is None


def test_scenario_keys_of_the_valid_range_and_the_pe_window() -> None:
    from pathlib import Path

    from hil_bench.errors import InputError
    from hil_bench.runner.assemble import build_ecu
    from hil_bench.scenario.load import load_scenario
    from hil_bench.scenario.params import check_params

    path = Path(__file__).resolve().parents[2] / "scenarios" / "abs_dry_asphalt.yaml"
    sets = [
        "ecu.xbs_observer.valid_min_speed_mps=8.0",
        "ecu.xbs_observer.augmented_state.valid_max_edge_interval_s=0.004",
        "ecu.xbs_observer.excitation.window_s=0.3",
    ]
    ecu = build_ecu(load_scenario(path, sets))
    assert ecu.switched_adaptive.params.valid_min_speed_mps == 8.0
    assert ecu.augmented_state.params.valid_max_edge_interval_s == 0.004
    assert ecu.excitation.params.window_s == 0.3
    assert ecu.excitation.params.period_s == ecu.setup.control_period_s
    for bad, key in (
        ("ecu.xbs_observer.excitation.window_s=-1", "ecu.xbs_observer.excitation"),
        ("ecu.xbs_observer.valid_min_speed_mps=-2", "ecu.xbs_observer"),
    ):
        with pytest.raises(InputError, match=key.replace(".", r"\.")):
            check_params(load_scenario(path, [bad]))
