"""What a session of node processes runs: one stop (``hil-bench run``) or many (``soak``).

All three nodes of a session read the same plan, so they agree on stop ``i``'s scenario and
run folder without telling each other; the plant announces the stop index in its
heartbeats (``Heartbeat.step`` while INACTIVE or ACTIVE), which is how a restarted ECU
finds the stop in progress.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from hil_bench.scenario.load import load_scenario
from hil_bench.scenario.schema import Scenario


@dataclass(frozen=True)
class Plan:
    """Stops cycle through ``scenarios``; stop i gets seed ``first_seed + i``."""

    scenarios: tuple[str, ...]
    overrides: tuple[str, ...]
    out: str
    stops: int | None = 1  #: None: until ``duration_s`` of wall time has passed
    duration_s: float | None = None
    first_seed: int | None = None  #: None: keep each scenario's own seed (single runs)
    #: the parts a node process checks when it loads a stop's scenario (None: all of them)
    parts: tuple[str, ...] | None = None

    @classmethod
    def single(cls, scenario: Path, overrides: list[str], out: Path) -> Plan:
        return cls((str(scenario),), tuple(overrides), str(out))

    @classmethod
    def read(cls, path: Path) -> Plan:
        data = json.loads(path.read_text())
        parts = data.get("parts")
        return cls(**{**data, "scenarios": tuple(data["scenarios"]),
                      "overrides": tuple(data["overrides"]),
                      "parts": None if parts is None else tuple(parts)})  # fmt: skip

    def write(self, path: Path) -> None:
        path.write_text(json.dumps(asdict(self), indent=2))

    @property
    def is_single(self) -> bool:
        return self.stops == 1

    def scenario(self, i: int) -> Scenario:
        overrides = list(self.overrides)
        if self.first_seed is not None:
            overrides.append(f"seed={self.first_seed + i}")
        return load_scenario(self.scenarios[i % len(self.scenarios)], overrides, self.parts)

    def run_dir(self, i: int) -> Path:
        return Path(self.out) if self.is_single else Path(self.out) / f"stop_{i:04d}"

    def more(self, i: int, elapsed_s: float) -> bool:
        """Whether stop ``i`` is to be run, ``elapsed_s`` into the session."""
        if self.stops is not None:
            return i < self.stops
        return self.duration_s is not None and elapsed_s < self.duration_s
