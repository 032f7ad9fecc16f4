"""Build everything a run builds from a validated scenario, step nothing: the last check of a load.

The schema bounds every key and the keys that bound each other; the parts themselves (plant,
encoder, sensors, ECU with its estimators, controller and diagnostics, the sensor- and
link-fault injectors, each node's link settings, the monitor's setup) check more in their
constructors. :func:`check_construction` builds each part once through the runner's own
builders (:func:`run_parts`), so a scenario that ``run`` would reject is rejected by
``validate`` too, as one :class:`~hil_bench.errors.InputError` naming the scenario key the
failing part is built from — never as a traceback halfway through a run. A node process checks
the parts it builds (:data:`NODE_PARTS`), and imports only their modules: the plant's start-up
does not load the ECU's.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Collection
from typing import Any

from hil_bench.errors import InputError
from hil_bench.scenario.schema import Scenario

#: The parts each node process builds, and so checks when it loads a scenario.
NODE_PARTS: dict[str, tuple[str, ...]] = {
    "plant": ("rig", "faults", "transport"),
    "ecu": ("ecu", "controller", "faults", "transport"),
    "monitor": ("checks", "transport"),
}

#: A part's error message that starts with the key path it concerns (``rig.brake: ...``).
_KEY_PREFIX = re.compile(r"^((?:rig|ecu|controller|faults|transport)(?:\.[A-Za-z_][\w\[\]]*)*): ")


#: Rig sections whose components name themselves first in their errors (``encoder teeth ...``).
_RIG_SECTIONS = ("wheel", "drum", "brake", "encoder", "sensors")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 240 else text[:237] + "..."


def run_parts(scenario: Scenario) -> dict[str, Callable[[], Any]]:
    """Builders of everything a run builds from the scenario, by the scenario key each comes from.

    ``hil-bench validate`` (and every load) calls each builder once without stepping anything,
    so a scenario a run would reject is rejected before anything runs; the runner builds the
    same parts through the same functions. Each builder imports its part's modules when called.
    """

    def rig() -> Any:
        from hil_bench.plant.plant import Plant
        from hil_bench.runner.plant_parts import plant_params

        return Plant(plant_params(scenario))

    def controller() -> Any:
        from hil_bench.runner.controllers import build_controller

        return build_controller(scenario)

    def ecu() -> Any:
        from hil_bench.runner.assemble import build_ecu

        return build_ecu(scenario)

    def faults() -> Any:
        from hil_bench.runner.link_setup import link_fault_filter
        from hil_bench.runner.plant_parts import build_sensor_faults

        return (
            build_sensor_faults(scenario),
            link_fault_filter(scenario, "sensors"),
            link_fault_filter(scenario, "commands"),
        )

    def checks() -> Any:
        from hil_bench.runner.assemble import monitor_setup

        return monitor_setup(scenario)

    return {"rig": rig, "controller": controller, "ecu": ecu, "faults": faults,
            "transport": lambda: link_settings(scenario), "checks": checks}  # fmt: skip


def link_settings(scenario: Scenario) -> dict[str, dict[str, Any]]:
    """Each node's ``open_link`` settings; a CAN interface python-can does not know is refused
    here, where the scenario is read, rather than by every node process at start-up."""
    from hil_bench.io.heartbeat import NODES
    from hil_bench.runner.link_setup import link_config

    settings = {node: link_config(scenario, node) for node in NODES}
    if scenario.transport.kind == "can":
        from can.interfaces import VALID_INTERFACES

        name = scenario.transport.can.interface
        if name not in VALID_INTERFACES:
            raise ValueError(
                f"transport.can.interface: {name!r} is not a python-can interface "
                "(udp_multicast, socketcan, virtual, ...)"
            )
    return settings


def check_construction(scenario: Scenario, file: str, parts: Collection[str] | None = None) -> None:
    """Build every part of the run once (or those named in ``parts``, :func:`run_parts`' keys);
    the first that fails raises an InputError."""
    for key, build in run_parts(scenario).items():
        if parts is not None and key not in parts:
            continue
        try:
            build()
        except (InputError, ImportError, MemoryError):
            raise  # already reported, or the installation / the machine, not the scenario
        except Exception as exc:  # any other failure of a part's constructor is bad input
            found = _one_line(exc)
            match = _KEY_PREFIX.match(found)
            path = key
            first_word = found.split(" ", 1)[0]
            if match and match.group(1).split(".")[0] == key:
                path, found = match.group(1), found[match.end() :]
            elif key == "rig" and first_word in _RIG_SECTIONS:  # "encoder angle errors ..."
                path = f"rig.{first_word}"
            raise InputError(
                file, path, f"values the {key} part of the run accepts", found
            ) from None
