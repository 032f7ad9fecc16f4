"""From a validated scenario to the run's parts: the plant side, the ECU, the monitor's setup.

One place maps scenario keys onto the pure cores, so the inproc run, the ``plant`` / ``ecu`` /
``monitor`` processes and ``replay`` build exactly the same objects from the same file (the
plant side alone: :mod:`hil_bench.runner.plant_parts`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hil_bench.ecu.diagnostics import DiagnosticsConfig, EcuDiagnostics
from hil_bench.ecu.ecu import Ecu, EcuSetup
from hil_bench.estimators.augmented_state import AugmentedStateObserver
from hil_bench.estimators.drum_speed import DrumSpeedFilter, DrumSpeedParams
from hil_bench.estimators.excitation import ExcitationMonitor
from hil_bench.estimators.switched_adaptive import SwitchedAdaptiveObserver
from hil_bench.estimators.wheel_speed import WheelSpeedEstimator
from hil_bench.estimators.xbs_model import PressureRateFilter, XbsRig, theta_true
from hil_bench.monitor.metrics import ideal_stop_distance
from hil_bench.monitor.monitor import MonitorSetup
from hil_bench.monitor.summary import RunContext
from hil_bench.plant.tyre import peak_mu
from hil_bench.runner.controllers import build_controller
from hil_bench.runner.plant_parts import PlantParts, fault_specs, plant_side
from hil_bench.scenario.params import (
    excitation_params,
    nominal_rig,
    observer_params,
    wheel_speed_params,
)
from hil_bench.scenario.schema import Scenario


def xbs_rig(scenario: Scenario) -> XbsRig:
    """The observers' rig constants: the ECU's nominal rig (``ecu.nominal``)."""
    rig = nominal_rig(scenario)
    return XbsRig.from_bar(
        radius_m=rig.wheel.radius_m,
        inertia_kgm2=rig.wheel.inertia_kgm2,
        vertical_load_n=rig.wheel.vertical_load_n,
        brake_gain_nm_per_bar=rig.brake.gain_nm_per_bar,
    )


def observers(scenario: Scenario) -> dict[str, Any]:
    """Fresh switched adaptive and augmented-state observers for this rig."""
    sa_params, aug_params = observer_params(scenario)
    rig = xbs_rig(scenario)
    return {
        "switched_adaptive": SwitchedAdaptiveObserver(sa_params, rig),
        "augmented_state": AugmentedStateObserver(aug_params, rig),
    }


def diagnostics_config(scenario: Scenario) -> DiagnosticsConfig:
    """What the ECU's plausibility checks know: rig constants and the encoder's tolerances.

    Tolerances follow docs/faults.md: 5× the pitch error std plus the pulse-width shift per
    edge, 2× the sum of the harmonic amplitudes, and the highest harmonic order. All from the
    ECU's nominal rig (``ecu.nominal``), never the plant's.
    """
    rig = nominal_rig(scenario)
    enc = rig.encoder
    pitch_rad = 2 * math.pi / enc.teeth
    harmonics = [(int(k), abs(a)) for k, a, _ in enc.harmonics_rad]
    return DiagnosticsConfig(
        edges_per_tooth=2 if enc.edges == "both" else 1,
        radius_m=rig.wheel.radius_m,
        inertia_kgm2=rig.wheel.inertia_kgm2,
        vertical_load_n=rig.wheel.vertical_load_n,
        brake_gain_nm_per_bar=rig.brake.gain_nm_per_bar,
        max_pressure_bar=rig.brake.max_pressure_bar,
        max_pressure_rate_bar_per_s=rig.brake.max_rate_bar_per_s,
        brake_delay_s=rig.brake.delay_s,
        brake_time_constant_s=rig.brake.time_constant_s,
        edge_angle_error_max_rad=max(
            2.5e-4, 5 * enc.pitch_error_std_rad + abs(enc.pulse_width_error) * pitch_rad
        ),
        harmonic_error_max_rad=max(3.0e-3, 2 * sum(a for _, a in harmonics)),
        harmonic_order_max=max([2, *(k for k, _ in harmonics)]),
        pressure_noise_std_bar=rig.sensors.pressure_noise_std_bar,
        drum_speed_noise_std_mps=rig.sensors.drum_speed_noise_std_mps,
        pressure_noise_max_bar=max(0.5, 5 * rig.sensors.pressure_noise_std_bar),
        drum_speed_noise_max_mps=max(0.03, 5 * rig.sensors.drum_speed_noise_std_mps),
        # the drum's momentum check (a rig constant: ``ecu.nominal`` has no drum section)
        drum_equivalent_mass_kg=(
            rig.drum.equivalent_mass_kg if rig.drum.mode == "inertial" else None
        ),
    )


def build_ecu(scenario: Scenario) -> Ecu:
    """The ECU: built from the nominal rig (``ecu.nominal``) only; the plant runs on ``rig``."""
    period = 1.0 / scenario.controller.rate_hz
    rig = nominal_rig(scenario)
    obs = observers(scenario)
    setup = EcuSetup(
        radius_m=rig.wheel.radius_m,
        timer_tick_s=rig.encoder.timer_tick_s,
        control_period_s=period,
        braking_start_s=scenario.braking.start_s,
        stop_speed_mps=scenario.braking.stop_speed_mps,
        max_pressure_bar=rig.brake.max_pressure_bar,
        use_true_signals=scenario.controller.signals == "true",
    )
    return Ecu(
        setup,
        WheelSpeedEstimator(wheel_speed_params(scenario)),
        DrumSpeedFilter(DrumSpeedParams(period_s=period)),
        PressureRateFilter(),
        obs["switched_adaptive"],
        obs["augmented_state"],
        build_controller(scenario),
        EcuDiagnostics(
            rig.encoder.teeth, rig.encoder.timer_tick_s, period, diagnostics_config(scenario)
        ),
        ExcitationMonitor(excitation_params(scenario)),
    )


@dataclass
class Assembly(PlantParts):
    """The parts of one run, built from its scenario: the plant side and the ECU."""

    ecu: Ecu

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Assembly:
        return cls(**plant_side(scenario), ecu=build_ecu(scenario))


def ideal_distance(scenario: Scenario, v_onset_mps: float) -> float | None:
    """DESIGN §5 ideal distance: peak friction from the onset to the stop speed (inertial drum)."""
    rig = scenario.rig
    if rig.drum.mode != "inertial" or scenario.controller.type == "none":
        return None
    g_eq = rig.wheel.vertical_load_n / rig.drum.equivalent_mass_kg
    segments = [(t, peak_mu(p) * g_eq) for t, p in scenario.road.segments()]
    return ideal_stop_distance(
        v_onset_mps, scenario.braking.stop_speed_mps, scenario.braking.start_s, segments
    )


def monitor_setup(
    scenario: Scenario, transport: str | None = None, mode: str | None = None
) -> MonitorSetup:
    """The monitor's view of the run: the road (for μ_peak, θ) and the metric context."""
    schedule = scenario.road.schedule()
    rig = scenario.rig
    braking = rig.drum.mode == "inertial" and scenario.controller.type != "none"
    context = RunContext(
        scenario=scenario.name,
        transport=transport or scenario.transport.kind,
        mode=mode or scenario.transport.mode,
        onset_s=scenario.braking.start_s,
        stop_speed_mps=scenario.braking.stop_speed_mps,
        radius_m=rig.wheel.radius_m,
        ideal_distance_m=None,  # from v_x at the onset, see MonitorSetup.ideal_distance
        checks=dict(scenario.checks),
        braking=braking,
    )
    return MonitorSetup(
        context=context,
        timer_tick_s=rig.encoder.timer_tick_s,
        control_period_s=1.0 / scenario.controller.rate_hz,
        gamma_nm_per_bar=rig.brake.gain_nm_per_bar,
        mu_peak_at=lambda t: peak_mu(schedule.at(t)),
        theta_true_at=lambda t: theta_true(schedule.at(t)),
        oracles=lambda: observers(scenario),
        ideal_distance=lambda v_onset: ideal_distance(scenario, v_onset) if braking else None,
        fault_specs=tuple(fault_specs(scenario)),
    )
