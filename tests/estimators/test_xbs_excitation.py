"""The persistency-of-excitation monitor: M(t) = ∫_{t−T}^{t} ΨᵀΨ dτ against numpy, and its
eigenvalues as the ECU reports them in every period."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_bench.estimators.excitation import ExcitationMonitor, ExcitationParams
from hil_bench.runner.assemble import Assembly
from hil_bench.scenario.load import load_scenario

DT = 1e-3
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_running_sums_match_numpy_over_a_long_run() -> None:
    """5000 pushes through a 200-period window: the O(1) running sums equal a fresh numpy sum."""
    rng = np.random.default_rng(7)
    mon = ExcitationMonitor(ExcitationParams(window_s=0.2, period_s=DT))
    psis = rng.normal(size=(5000, 2, 2)) * rng.lognormal(0.0, 2.0, size=(5000, 1, 1))
    for k, psi in enumerate(psis):
        mon.push(tuple(map(tuple, psi)))
        if k % 97 == 0 or k > 4990:
            window = psis[max(0, k - 199) : k + 1]
            m = np.einsum("kji,kjl->il", window, window) * DT  # Σ ΨᵀΨ dt
            assert np.allclose(mon.matrix(), m, rtol=1e-9, atol=1e-12 * np.abs(m).max())
            lo, hi = mon.eigenvalues()
            ref = np.linalg.eigvalsh(m)
            assert hi == pytest.approx(ref[1], rel=1e-9)
            assert lo == pytest.approx(max(ref[0], 0.0), rel=1e-6, abs=1e-9 * ref[1])


def test_rank_deficient_window_after_large_excitation_gives_zero() -> None:
    """Huge Ψ leave the window; then a rank-one Ψ: λ_min is 0 to rounding (no drift kept)."""
    mon = ExcitationMonitor(ExcitationParams(window_s=0.2, period_s=DT))
    for k in range(200):
        mon.push(((1e4 * np.sin(k), 0.0), (3e3, 1e4 * np.cos(k))))
    for _ in range(400):
        mon.push(((1.0, 0.0), (2.0, 0.0)))  # Ψ e₂ = 0: not exciting
    lo, hi = mon.eigenvalues()
    assert hi == pytest.approx(0.2 * 5.0, rel=1e-12)
    assert 0.0 <= lo <= 1e-15


def test_matches_the_integral_of_a_continuous_regressor() -> None:
    """Ψ(t) = [[sin ωt, 0], [0.5 cos ωt, 0.3]] sampled at each period's end (rectangle rule)
    against a fine trapezoid integral of ΨᵀΨ over [t − T, t]: equal to O(dt)."""
    w, T = 2 * np.pi * 3.0, 0.2
    mon = ExcitationMonitor(ExcitationParams(window_s=T, period_s=DT))

    def psi(t):
        return np.array([[np.sin(w * t), 0.0], [0.5 * np.cos(w * t), 0.3]])

    for k in range(1, 1001):
        t = k * DT
        mon.push(tuple(map(tuple, psi(t))))
        if k >= 200 and k % 50 == 0:
            fine = np.linspace(t - T, t, 20001)
            p = np.stack([psi(x) for x in fine])
            m = np.trapezoid(np.einsum("kji,kjl->kil", p, p), fine, axis=0)
            assert np.allclose(mon.matrix(), m, atol=2 * DT * np.abs(m).max())
            assert np.allclose(mon.eigenvalues(), np.linalg.eigvalsh(m), rtol=0.02, atol=1e-4)


def test_the_ecu_reports_the_eigenvalues_of_its_observers_regressor() -> None:
    """In a closed-loop stop, the ECU's pe_eig_min/max of each period equal the eigenvalues of
    Σ ΨᵀΨ dt over the last 200 periods of the Ψ its switched adaptive observer had (numpy)."""
    assembly = Assembly.from_scenario(load_scenario(SCENARIOS / "abs_dry_asphalt.yaml"))
    ecu = assembly.ecu
    n = ecu.excitation._n
    assert n == round(0.2 / ecu.setup.control_period_s)
    psis, reported, valid = [], [], []
    command = None
    for _ in range(1200):
        frame, _ = assembly.plant.step(command)
        cmd, est = ecu.step(frame.edges, frame.pressure, frame.drum_speed, frame.period_end)
        command = cmd.pressure_cmd_bar
        psis.append(np.array(ecu.switched_adaptive.psi))
        reported.append((est.pe_eig_min, est.pe_eig_max))
        valid.append((est.xbs_switched_adaptive_valid, est.xbs_augmented_state_valid))
    psis_a = np.stack(psis)
    dt = ecu.setup.control_period_s
    for k in range(250, 1200, 37):
        window = psis_a[k - n + 1 : k + 1]
        ref = np.linalg.eigvalsh(np.einsum("kji,kjl->il", window, window) * dt)
        assert reported[k][1] == pytest.approx(ref[1], rel=1e-9)
        assert reported[k][0] == pytest.approx(max(ref[0], 0.0), rel=1e-6, abs=1e-12 * ref[1])
    # braking from 0.2 s at 25 m/s: the estimates are valid for most of the first second
    assert np.mean([v for v, _ in valid[300:1000]]) > 0.5
    assert max(hi for _, hi in reported) > 0
