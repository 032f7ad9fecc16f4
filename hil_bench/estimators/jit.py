"""numba for the estimators' kernels, switchable: ``HIL_BENCH_JIT=0`` runs the same source as
plain Python (no fastmath, so both give the same bits; ``hil-bench bench xbs --both``)."""

from __future__ import annotations

import functools
import os
import types
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)

#: the kernel modules' warm-ups not run yet (:func:`warm_up`)
_WARM_UPS: list[Callable[[], None]] = []
#: a kernel module's globals with each kernel replaced by its plain source (:func:`python`)
_PLAIN_GLOBALS: dict[int, dict] = {}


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


def at_warm_up(*, compiled: bool | None = None) -> Callable[[F], F]:
    """Register the decorated function, which calls a module's kernels once on neutral
    inputs, for :func:`warm_up`; ``compiled``: whether the module's kernels are numba's
    (default: :func:`jit_enabled`; with numba disabled there is nothing to load)."""

    def register(fn: F) -> F:
        if jit_enabled() if compiled is None else compiled:
            _WARM_UPS.append(fn)
        return fn

    return register


def warm_up() -> None:
    """Load (or compile) the machine code of every kernel imported so far, now.

    A process that steps the ECU or the observers calls this at start-up, before its first
    period: the first call of a kernel would otherwise load it inside that period (≈ 0.3–2 s
    with a warm cache; a lockstep plant gives up on a command after 2 s). Import and
    construction stay free of it, so a process that only builds the parts (``validate``, the
    supervisor, the plant node) never pays for it.
    """
    while _WARM_UPS:
        _WARM_UPS.pop(0)()


@functools.cache
def python(fn: F) -> F:
    """Kernel ``fn``'s Python source, calling the other kernels' Python source too (``fn``
    itself with numba disabled): for the calls at construction and reset, which then load
    no machine code (:func:`warm_up`) and give the same bits (no fastmath)."""
    py = getattr(fn, "py_func", None)
    if py is None:
        return fn
    plain = types.FunctionType(py.__code__, _plain(py.__globals__), py.__name__, py.__defaults__)
    return plain  # type: ignore[return-value]


def _plain(module_globals: dict) -> dict:
    """A copy of ``module_globals`` whose kernels are their Python source (:func:`python`)."""
    key = id(module_globals)
    if key not in _PLAIN_GLOBALS:
        plain = _PLAIN_GLOBALS[key] = dict(module_globals)
        for name, value in module_globals.items():
            if hasattr(value, "py_func"):
                plain[name] = python(value)
    return _PLAIN_GLOBALS[key]


def loaded_or_python(fn: F) -> F:
    """Kernel ``fn`` itself once its machine code is loaded (after :func:`warm_up`), else its
    Python source (:func:`python`): for the calls that may come before the warm-up, such as the
    resets at construction, which then never load machine code; the same bits either way."""
    return fn if getattr(fn, "overloads", None) else python(fn)
