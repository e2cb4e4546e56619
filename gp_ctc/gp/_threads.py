"""Optional limit on BLAS threads during fitting (uses threadpoolctl when it is installed)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["blas_limit"]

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
