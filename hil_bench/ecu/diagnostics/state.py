"""Checks whose per-sample state lives in float arrays, so one compiled kernel can step several.

A check keeps its state in ``_s`` and its constants in ``_c`` (plain float64 arrays; flags and
counts as exact small integers, ``NaN`` for "none yet"). Its own methods call its kernels on
them, so it works alone (the tests build them one by one); :class:`EcuDiagnostics` moves the
arrays of one sensor's checks into one pair (:func:`pack`), whose kernel then steps them all
in one call — a numba call costs ≈ 0.5 µs however much it does, a Python method call of
each check more than that (issue 10.3, ``hil-bench bench ecu``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

from hil_bench.estimators.jit import python

K = TypeVar("K", bound=Callable)


def loaded(kernel: K) -> K:
    """``kernel`` once its machine code is loaded (or with numba off), its Python source before
    (the same bits, :func:`~hil_bench.estimators.jit.python`): for resets, which run both at
    construction — the ECU's constructor resets its parts, and building loads no machine code
    (:func:`~hil_bench.estimators.jit.warm_up`) — and at run time, where the kernel is fast."""
    return kernel if getattr(kernel, "signatures", True) else python(kernel)


class ArrayChecked:
    """A check with its state in ``self._s`` and its constants in ``self._c``."""

    _s: np.ndarray
    _c: np.ndarray

    def bind(self, s: np.ndarray, c: np.ndarray) -> None:
        """Keep state and constants in ``s`` and ``c`` (views into a sensor's packed arrays):
        the current values are copied there, and every method uses them from now on."""
        s[:] = self._s
        c[:] = self._c
        self._s, self._c = s, c


def pack(checks: Sequence[ArrayChecked]) -> tuple[np.ndarray, np.ndarray]:
    """One state and one constant array for ``checks``, each check bound to its slice.

    Layout: the constants begin with a header of 2·len(checks) offsets — where each check's
    state and constants begin — so a kernel finds every slice (``s[o:o + n]``) from ``c``.
    """
    s_sizes = [len(ch._s) for ch in checks]
    c_sizes = [len(ch._c) for ch in checks]
    head = 2 * len(checks)
    s = np.zeros(sum(s_sizes))
    c = np.zeros(head + sum(c_sizes))
    s_at, c_at = 0, head
    for i, ch in enumerate(checks):
        c[2 * i], c[2 * i + 1] = s_at, c_at
        ch.bind(s[s_at : s_at + s_sizes[i]], c[c_at : c_at + c_sizes[i]])
        s_at += s_sizes[i]
        c_at += c_sizes[i]
    return s, c
