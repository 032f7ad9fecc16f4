"""Augmented-state XBS observer (Hoàng et al. 2013, 2014): the baseline of the slides.

The same model and switched observer as :mod:`hil_bench.estimators.switched_adaptive`, with
θ = (c, d) not estimated but fixed at a nominal road — this is what "requires (some) knowledge
about the road conditions" means in the slides' state of the art. With Γ = 0 observer (3a)
reduces to

    dŵ/dt = A(t,y) ŵ + B u + Ψ(t,u,y) θ_nom + K(t,y)(y − C ŵ),   ẑ2 = ŵ2 − (c_nom/a) ŵ1

with the switched gain (4), its Theorem 1 conditions, the dwell time and the low-speed freeze
unchanged, so that the comparison isolates the value of adapting θ. On the nominal road it is
unbiased; on any other road the wrong θ_nom biases ẑ2 (tests/estimators/test_xbs_observers.py).

References: T.B. Hoàng, W. Pasillas-Lépine, M. Netto (2013), ACC; T.B. Hoàng,
W. Pasillas-Lépine, A. De Bernardinis, M. Netto (2014), IEEE TCST 22(6); slides Part I.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil_bench.estimators import xbs_kernels
from hil_bench.estimators.switched_adaptive import (
    SwitchedAdaptiveObserver,
    SwitchedAdaptiveParams,
    complete_and_check_common,
)
from hil_bench.estimators.xbs_model import BurckhardtLike, XbsRig, theta_true

# The preset table and its record type are road data the ECU may know (a nominal road), not
# plant truth; importing them does not import the plant's model.
from hil_bench.plant.tyre import ROAD_PRESETS, BurckhardtParams


def resolve_road(road: str | BurckhardtLike) -> BurckhardtLike:
    """A road preset name (the plant's table, e.g. ``dry_asphalt``) or Burckhardt coefficients."""
    if isinstance(road, str):
        try:
            return ROAD_PRESETS[road]
        except KeyError:
            raise ValueError(
                f"unknown nominal road {road!r}; known: {sorted(ROAD_PRESETS)}"
            ) from None
    for name in ("c1", "c2", "c3"):
        if not math.isfinite(getattr(road, name, math.nan)):
            raise ValueError(f"nominal road needs finite Burckhardt {name}, got {road!r}")
    return road


@dataclass(frozen=True)
class AugmentedStateParams:
    """Baseline observer parameters (scenario section ``ecu.augmented_state``).

    Gains, dwell time and freeze speed have the meaning (and defaults) of
    :class:`SwitchedAdaptiveParams`; ``nominal_road`` (a preset name, or Burckhardt coefficients:
    in YAML ``{c1: .., c2: .., c3: ..}``) fixes θ = (c2, c2·c3) of that road.
    """

    nominal_road: str | BurckhardtParams = "dry_asphalt"
    k1_pos: float = SwitchedAdaptiveParams.k1_pos
    k2_pos: float = SwitchedAdaptiveParams.k2_pos
    k1_neg: float | None = None
    k2_neg: float | None = None
    xbs0: float = SwitchedAdaptiveParams.xbs0
    dwell_time_s: float = SwitchedAdaptiveParams.dwell_time_s
    min_speed_mps: float = SwitchedAdaptiveParams.min_speed_mps
    valid_min_speed_mps: float = SwitchedAdaptiveParams.valid_min_speed_mps
    valid_max_edge_interval_s: float = SwitchedAdaptiveParams.valid_max_edge_interval_s
    lambda_dot: str = SwitchedAdaptiveParams.lambda_dot
    z1_deadzone_mps2: float = SwitchedAdaptiveParams.z1_deadzone_mps2
    max_substeps: int = SwitchedAdaptiveParams.max_substeps
    xbs_min: float = SwitchedAdaptiveParams.xbs_min  #: range of the reported ẑ2 (shared)
    xbs_max: float = SwitchedAdaptiveParams.xbs_max

    def __post_init__(self) -> None:
        complete_and_check_common(self)
        resolve_road(self.nominal_road)

    @property
    def theta_nominal(self) -> tuple[float, float]:
        """θ of the nominal road, plant convention."""
        return theta_true(resolve_road(self.nominal_road))


class AugmentedStateObserver(SwitchedAdaptiveObserver):
    """Switched observer with θ held at the nominal road; same surface as the adaptive one.

    Its period is the kernel :func:`hil_bench.estimators.xbs_kernels.as_period`: with Γ = 0, Υ
    does not act on ŵ, so only the two states ŵ are integrated (Υ stays 0).
    """

    _adapt = False
    _kernel = staticmethod(xbs_kernels.as_step)

    def __init__(self, params: AugmentedStateParams, rig: XbsRig) -> None:
        self.baseline_params = params
        c, d = params.theta_nominal
        shared = SwitchedAdaptiveParams(
            k1_pos=params.k1_pos,
            k2_pos=params.k2_pos,
            k1_neg=params.k1_neg,
            k2_neg=params.k2_neg,
            theta0_c=c,
            theta0_d=d,
            theta_c_min=c,  # a box of one point: θ̂ stays the nominal road's
            theta_c_max=c,
            theta_d_min=d,
            theta_d_max=d,
            xbs0=params.xbs0,
            dwell_time_s=params.dwell_time_s,
            min_speed_mps=params.min_speed_mps,
            valid_min_speed_mps=params.valid_min_speed_mps,
            valid_max_edge_interval_s=params.valid_max_edge_interval_s,
            lambda_dot=params.lambda_dot,
            z1_deadzone_mps2=params.z1_deadzone_mps2,
            max_substeps=params.max_substeps,
            xbs_min=params.xbs_min,
            xbs_max=params.xbs_max,
        )
        super().__init__(shared, rig)

    def reset(self, z1: float = 0.0, theta0: tuple[float, float] | None = None) -> None:
        """Restart at ẑ1 = z1; θ stays the nominal road's (``theta0`` is rejected if it differs)."""
        nominal = self.baseline_params.theta_nominal
        if theta0 is not None and tuple(theta0) != nominal:
            raise ValueError(f"the augmented-state observer's θ is fixed at {nominal}")
        super().reset(z1, nominal)
