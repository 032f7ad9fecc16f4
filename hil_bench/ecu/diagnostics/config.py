"""What the ECU's diagnostics know of the rig and its sensors, and the margins of their checks.

The parameter object is passed in at construction (``EcuDiagnostics(..., config)``): the
runner fills it from the scenario (``hil_bench.runner.assemble.diagnostics_config``), so the
diagnostics see only what the calibration says, never the plant's own parameters.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class DiagnosticsConfig:
    """What the ECU knows of its rig and sensors, and the margins of its checks.

    Rig defaults are the ``tudelft`` preset (representative, not measured: DESIGN §2); the
    runner fills them from the scenario. Tolerances are the worst cases the checks must
    accept from a healthy rig.
    """

    edges_per_tooth: int = 1  #: 1 rising edges, 2 both edges
    radius_m: float = 0.30
    inertia_kgm2: float = 1.2
    vertical_load_n: float = 3000.0
    brake_gain_nm_per_bar: float = 20.0
    max_pressure_bar: float = 150.0
    max_pressure_rate_bar_per_s: float = 3000.0
    brake_delay_s: float = 0.003
    brake_time_constant_s: float = 0.010
    #: highest friction of any road (Burckhardt dry asphalt peaks at 1.17) with margin
    mu_max: float = 1.3
    #: bounds of dμ/dλ: smallest at zero slip (ice: c1 c2 = 15.3), largest (dry: 30.7)
    xbs_min: float = 10.0
    xbs_max: float = 35.0
    max_drum_accel_mps2: float = 15.0  #: inertial drum μ_max F_z/M ≈ 11; speed profiles
    max_drum_speed_mps: float = 100.0
    #: relative uncertainty of brake gain and inertia used in the dynamic bounds
    model_tolerance: float = 0.15
    wheel_accel_margin_radps2: float = 20.0  #: bearing drag, unmodelled torques
    # encoder errors a healthy encoder may have (defaults ≈ 2-5× the tudelft preset)
    edge_angle_error_max_rad: float = 2.5e-4  #: per edge: pitch + pulse-width (5σ of 5e-5)
    harmonic_error_max_rad: float = 3.0e-3  #: amplitude of the smooth error (1.5 mrad ecc.)
    harmonic_order_max: int = 2  #: eccentricity 1/rev, tilt 2/rev
    #: edge-time noise statistic (EDGE_JITTER): judged above this speed, over this many
    #: fourth differences, beyond this factor of a healthy encoder's level
    jitter_min_speed_radps: float = 30.0
    jitter_window: int = 8
    jitter_factor: float = 3.0
    dropout_edges: int = 3  #: edges that must be missing before ENCODER_DROPOUT
    # sensors: nominal noise (standard deviation) and what is tolerated
    pressure_noise_std_bar: float = 0.0
    drum_speed_noise_std_mps: float = 0.0
    pressure_noise_max_bar: float = 0.5
    drum_speed_noise_max_mps: float = 0.03
    noise_window: int = 16  #: samples of the robust noise estimate
    pressure_residual_bar: float = 2.0  #: allowed |measured − actuator model|, absolute ...
    pressure_residual_rel: float = 0.05  #: ... plus relative
    #: residual trend (drift): window, what it may move on its own, the lag error allowed
    pressure_trend_window_s: float = 0.02
    pressure_trend_bar: float = 0.3
    pressure_lag_tolerance_s: float = 0.003
    free_rolling_pressure_bar: float = 0.5  #: below: the brake torque is negligible
    free_rolling_mu: float = 0.02  #: tyre force bound that keeps the tyre linear on ice
    free_rolling_settle_s: float = 0.1
    #: momentum balance of wheel and drum (``drum_model``): the drum's equivalent mass M_eq
    #: (None: not an inertial drum, or unknown: the check is off), the means' length L, the
    #: trend's window W, the relative calibration error of R M_eq, I and γ_b, and the
    #: unmodelled torques (bearings) on wheel and drum
    drum_equivalent_mass_kg: float | None = None
    drum_momentum_average_s: float = 0.02
    drum_momentum_window_s: float = 0.04
    drum_momentum_tolerance: float = 0.01
    drum_momentum_torque_nm: float = 2.0
    # links and time
    stale_after_s: float = 0.005
    delay_limit_periods: float = 2.5
    # degradation
    hold_s: float = 0.05  #: a flag keeps its degradation this long after it was last raised
    fallback_hold_s: float = 0.1
    observer_reset_after_s: float = 0.1  #: a freeze this long resets the observers
    encoder_burst: int = 3  #: encoder anomalies within ``hold_s`` that force the ABS fallback

    def __post_init__(self) -> None:
        positive = (
            "radius_m", "inertia_kgm2", "vertical_load_n", "brake_gain_nm_per_bar",
            "max_pressure_bar", "max_pressure_rate_bar_per_s", "brake_time_constant_s", "mu_max",
            "xbs_min", "xbs_max", "max_drum_accel_mps2", "max_drum_speed_mps",
            "wheel_accel_margin_radps2", "edge_angle_error_max_rad", "pressure_noise_max_bar",
            "drum_speed_noise_max_mps", "pressure_trend_window_s", "pressure_trend_bar",
            "stale_after_s", "delay_limit_periods", "hold_s", "drum_momentum_average_s",
            "drum_momentum_window_s",
        )  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.drum_equivalent_mass_kg is not None and not self.drum_equivalent_mass_kg > 0:
            raise ValueError(
                f"drum_equivalent_mass_kg must be > 0, got {self.drum_equivalent_mass_kg}"
            )
        if self.drum_momentum_tolerance < 0 or self.drum_momentum_torque_nm < 0:
            raise ValueError("drum_momentum_tolerance and drum_momentum_torque_nm must be >= 0")
        if self.edges_per_tooth not in (1, 2):
            raise ValueError(f"edges_per_tooth must be 1 or 2, got {self.edges_per_tooth}")
        if self.pressure_noise_max_bar < 2 * self.pressure_noise_std_bar:
            raise ValueError("pressure_noise_max_bar must be >= 2 x the nominal noise")
        if self.drum_speed_noise_max_mps < 2 * self.drum_speed_noise_std_mps:
            raise ValueError("drum_speed_noise_max_mps must be >= 2 x the nominal noise")
