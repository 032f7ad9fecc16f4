"""The parameters of the ECU's estimators and of the controller, from a scenario.

``ecu.wheel_speed``, ``ecu.xbs_observer`` and ``controller.params`` are validated against the
frozen dataclasses that live next to each core (one definition of every key), with what the
scenario already fixes elsewhere — the encoder's teeth, edges and timer, the rig's maximum
pressure, the stop speed — filled in unless the section sets it. :func:`check_params` runs at
load time, so ``validate`` reports a bad gain with exit code 2 before anything runs.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

from hil_bench.scenario.schema import Rig, Scenario
from hil_bench.scenario.sections import parse_section

#: controller.type -> (controller class, its parameters dataclass), as "module:name"
CONTROLLERS: dict[str, tuple[str, str]] = {
    "five_phase": (
        "hil_bench.control.five_phase:FivePhaseAbs",
        "hil_bench.control.five_phase:FivePhaseParams",
    ),
    "xbs_hybrid": (
        "hil_bench.control.xbs_hybrid:XbsHybridAbs",
        "hil_bench.control.xbs_hybrid:XbsHybridParams",
    ),
    "pressure_profile": (
        "hil_bench.control.pressure_profile:PressureProfile",
        "hil_bench.control.pressure_profile:PressureProfileParams",
    ),
    "none": (
        "hil_bench.control.pressure_profile:PressureProfile",
        "hil_bench.control.pressure_profile:PressureProfileParams",
    ),
    "slip_truth": (
        "hil_bench.control.slip_truth:SlipTruthController",
        "hil_bench.control.slip_truth:SlipTruthParams",
    ),
}


def load_ref(ref: str) -> Any:
    module, name = ref.split(":")
    return getattr(importlib.import_module(module), name)


def _file(scenario: Scenario) -> str:
    return str(scenario.source_path or scenario.name)


def _fill(cls: type, derived: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    names = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in derived.items() if k in names} | dict(given)


def nominal_rig(scenario: Scenario) -> Rig:
    """The rig as the ECU knows it: ``rig`` with ``ecu.nominal``'s keys (DESIGN §10)."""
    return scenario.ecu.nominal.resolve(scenario.rig)


def wheel_speed_params(scenario: Scenario) -> Any:
    """``ecu.wheel_speed``: the ECU knows its nominal encoder (teeth, edges, timer) and rig."""
    from hil_bench.estimators.wheel_speed import WheelSpeedParams

    rig = nominal_rig(scenario)
    enc = rig.encoder
    wheel, brake = rig.wheel, rig.brake
    derived = {"teeth": enc.teeth, "edges": enc.edges, "timer_tick_s": enc.timer_tick_s}
    # the model-aided method's nominal rig, and the method a braking scenario defaults to
    derived |= {
        "method": DEFAULT_METHOD_BRAKING if braking(scenario) else DEFAULT_METHOD_FREE_ROLLING,
        "radius_m": wheel.radius_m,
        "inertia_kgm2": wheel.inertia_kgm2,
        "vertical_load_n": wheel.vertical_load_n,
        "brake_gain_nm_per_bar": brake.gain_nm_per_bar,
    }
    section = _fill(WheelSpeedParams, derived, scenario.ecu.wheel_speed)
    return parse_section(WheelSpeedParams, section, _file(scenario), "ecu.wheel_speed")


#: ``ecu.wheel_speed.method`` when the scenario brakes (a controller other than ``none``): the
#: model-aided filter (docs/results/xbs_abs.md); without a brake the compensated fit, whose
#: encoder compensation the Part II references measure (docs/results/wheel_speed.md).
DEFAULT_METHOD_BRAKING = "model_aided"
DEFAULT_METHOD_FREE_ROLLING = "compensated"


def braking(scenario: Scenario) -> bool:
    """The scenario commands the brake (its controller is not ``none``)."""
    return scenario.controller.type != "none"


def observer_params(scenario: Scenario) -> tuple[Any, Any]:
    """``ecu.xbs_observer`` (switched adaptive) and its ``augmented_state`` subsection."""
    from hil_bench.estimators.augmented_state import AugmentedStateParams
    from hil_bench.estimators.switched_adaptive import SwitchedAdaptiveParams

    section = dict(scenario.ecu.xbs_observer)
    augmented = section.pop("augmented_state", {})
    section.pop("excitation", None)  # excitation_params
    file = _file(scenario)
    return (
        parse_section(SwitchedAdaptiveParams, section, file, "ecu.xbs_observer"),
        parse_section(AugmentedStateParams, augmented, file, "ecu.xbs_observer.augmented_state"),
    )


def excitation_params(scenario: Scenario) -> Any:
    """``ecu.xbs_observer.excitation``: the PE monitor's window (the period is the control's)."""
    from hil_bench.estimators.excitation import ExcitationParams

    derived = {"period_s": 1.0 / scenario.controller.rate_hz}
    section = _fill(ExcitationParams, derived, scenario.ecu.xbs_observer.get("excitation", {}))
    return parse_section(ExcitationParams, section, _file(scenario), "ecu.xbs_observer.excitation")


def controller_params(scenario: Scenario) -> Any:
    """``controller.params`` of the controller type (``none`` is a constant 0 bar profile)."""
    ctl = scenario.controller
    cls = load_ref(CONTROLLERS[ctl.type][1])
    derived = {
        "max_pressure_bar": nominal_rig(scenario).brake.max_pressure_bar,
        "stop_speed_mps": scenario.braking.stop_speed_mps,
        "profile_bar": ((0.0, 0.0),)
        if ctl.profile_bar is None
        else tuple(map(tuple, ctl.profile_bar)),
    }
    return parse_section(cls, _fill(cls, derived, ctl.params), _file(scenario), "controller.params")


def check_process_faults(scenario: Scenario) -> None:
    """``process_restart`` kills a real process: an ECU behind a link, on the realtime clock
    (a plant restart is the soak's: ``hil-bench soak --restart plant``)."""
    from hil_bench.errors import InputError

    t = scenario.transport
    if t.kind == "inproc" and t.mode != "fast":
        raise InputError(_file(scenario), "transport.mode", "fast with kind inproc (lockstep and "
                         "realtime need a link: kind zenoh or can)", t.mode)  # fmt: skip
    for i, fault in enumerate(scenario.faults):
        if fault.kind != "process_restart":
            continue
        if fault.process != "ecu":
            expected = "ecu (a plant restart is the soak's: hil-bench soak --restart plant)"
            raise InputError(_file(scenario), f"faults[{i}].process", expected, repr(fault.process))
        if t.kind == "inproc" or t.mode != "realtime":
            raise InputError(_file(scenario), f"faults[{i}].kind", "process_restart only with "
                             "transport zenoh or can in realtime mode",
                             f"transport {t.kind}, mode {t.mode}")  # fmt: skip


def check_params(scenario: Scenario) -> None:
    """Build every parameter set once: the first bad key raises InputError (exit code 2)."""
    wheel_speed_params(scenario)
    observer_params(scenario)
    excitation_params(scenario)
    controller_params(scenario)
    check_process_faults(scenario)
