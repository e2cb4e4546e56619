"""Optional limit on BLAS threads during fitting (uses threadpoolctl when it is installed)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["blas_limit"]


@contextlib.contextmanager
def blas_limit(threads: int | None) -> Iterator[None]:
    """Limit BLAS to ``threads`` threads inside the block; no-op for None or no threadpoolctl."""
    if threads is None:
        yield
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional dependency
        yield
        return
    with threadpool_limits(limits=int(threads), user_api="blas"):
        yield
