"""Compile (or load) every kernel the ECU and the monitor step, once, and leave it in numba's
on-disk cache: the processes started after this load machine code instead of each compiling
it. ``make test`` runs it first — on a fresh clone its pytest workers and their node processes
would otherwise compile the same kernels side by side (≈ 8 s of CPU each)."""

from __future__ import annotations

import time

import hil_bench.runner.assemble  # noqa: F401 (imports every kernel module the ECU steps)
from hil_bench.estimators import jit


def main() -> int:
    start = time.perf_counter()
    jit.warm_up()
    print(f"kernels ready in {time.perf_counter() - start:.1f} s (numba cache next to each module)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
