"""Threads of a fit: an optional BLAS limit (threadpoolctl) and the process's share of cores."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

__all__ = ["blas_limit", "core_share", "fit_threads"]

_CORES: list[int] = []  # the innermost fit_threads() setting, if any

_CONTROLLER: list = []  # lazily created threadpoolctl.ThreadpoolController (or False)


def _controller():
    """Cached controller (cheap limits: ~10 us instead of ~300 us per use), or None."""
    if not _CONTROLLER:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - optional dependency
            _CONTROLLER.append(False)
        else:
            _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0] or None


@contextlib.contextmanager
def blas_limit(threads: int | None) -> Iterator[None]:
    """Limit BLAS to ``threads`` threads inside the block; no-op for None or no threadpoolctl."""
    ctl = None if threads is None else _controller()
    if ctl is None:
        yield
        return
    with ctl.limit(limits=int(threads), user_api="blas"):
        yield


def core_share() -> int:
    """Threads a fit of several outputs may run side by side: the innermost :func:`fit_threads`
    setting, else the number of cores."""
    return _CORES[-1] if _CORES else (os.cpu_count() or 1)


@contextlib.contextmanager
def fit_threads(threads: int) -> Iterator[None]:
    """Fits inside the block run at most ``threads`` outputs side by side (a process that
    shares the machine with others, as a sweep's worker with one core, sets 1)."""
    if int(threads) != threads or threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    _CORES.append(int(threads))
    try:
        yield
    finally:
        _CORES.pop()
