"""Build everything a run builds from a validated scenario, step nothing: the last check of a load.

The schema bounds every key and the keys that bound each other; the parts themselves (plant,
encoder, sensors, ECU with its estimators, controller and diagnostics, the sensor- and
link-fault injectors, each node's link settings, the monitor's setup) check more in their
constructors. :func:`check_construction` builds each part once through the runner's own
builders (:func:`hil_bench.runner.assemble.run_parts`), so a scenario that ``run`` would reject
is rejected by ``validate`` too, as one :class:`~hil_bench.errors.InputError` naming the
scenario key the failing part is built from — never as a traceback halfway through a run.
"""

from __future__ import annotations

import re

from hil_bench.errors import InputError
from hil_bench.scenario.schema import Scenario

#: A part's error message that starts with the key path it concerns (``rig.brake: ...``).
_KEY_PREFIX = re.compile(r"^((?:rig|ecu|controller|faults|transport)(?:\.[A-Za-z_][\w\[\]]*)*): ")


#: Rig sections whose components name themselves first in their errors (``encoder teeth ...``).
_RIG_SECTIONS = ("wheel", "drum", "brake", "encoder", "sensors")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 240 else text[:237] + "..."


def check_construction(scenario: Scenario, file: str) -> None:
    """Build every part of the run once; the first that fails raises an InputError."""
    from hil_bench.runner.assemble import run_parts

    for key, build in run_parts(scenario).items():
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
