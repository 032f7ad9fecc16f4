"""numba for the estimators' kernels, switchable: ``HIL_BENCH_JIT=0`` runs the same source as
plain Python (no fastmath, so both give the same bits; ``hil-bench bench xbs --both``)."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)


def jit_enabled() -> bool:
    """numba unless ``HIL_BENCH_JIT=0`` (read when a kernel module is loaded)."""
    return os.environ.get("HIL_BENCH_JIT", "1") != "0"


def kernel(fn: F) -> F:
    """``fn`` compiled by ``njit(cache=True)`` (machine code cached next to its module), or
    ``fn`` itself with numba disabled."""
    if not jit_enabled():
        return fn
    from numba import njit

    return njit(cache=True)(fn)
