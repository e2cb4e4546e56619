"""The worker process shared by every model of a process: jobs go out and results come back
through one pipe, handled in the caller's thread."""

from __future__ import annotations

import atexit
import contextlib
import os
import pickle
import sys
from collections import deque
from collections.abc import Callable, Iterator

__all__ = ["Worker", "shared_worker", "shutdown_worker", "start_worker"]

_SHARED: list[Worker] = []  # the process's worker, if started
_JOIN_SECONDS = 5.0  # shutdown: wait this long for the worker to stop before killing it


def _worker_init() -> None:
    """Run under the normal scheduling policy even when the control process runs under a
    real-time one (the worker must never preempt the control loop on a shared core)."""
    if hasattr(os, "sched_getscheduler") and os.sched_getscheduler(0) != os.SCHED_OTHER:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _warm_up() -> None:
    """Run the optimiser once on a small problem of each objective: the first L-BFGS-B run of
    a process is several times slower than the next ones (a late first result otherwise)."""
    import numpy as np

    from . import hyper

    X = np.random.default_rng(0).uniform(-1.0, 1.0, (200, 4))
    params = {"lengthscales": np.ones(4), "signal_var": 1.0, "noise_var": 0.1}
    for kind in ("vfe", "dtc"):
        hyper.optimize_params(X, np.sin(3.0 * X[:, 0]), X[:20], params, kind, maxiter=10)


def _serve(conn) -> None:
    """The worker's loop: a pickled ``(job_id, fn, arg)`` in, ``("done", job_id, ok, value)``
    out (``value`` the result, or the error's message; job_id None if the job could not be
    read); an empty message stops it."""
    _worker_init()
    _warm_up()
    conn.send(("ready", os.getpid()))
    while True:
        try:
            payload = conn.recv_bytes()
        except EOFError:  # the parent has gone
            break
        if not payload:
            break
        job_id = None
        try:
            job_id, fn, arg = pickle.loads(payload)
            reply = ("done", job_id, True, fn(arg))
        except Exception as exc:  # noqa: BLE001 - every failure goes back to the caller
            reply = ("done", job_id, False, f"{type(exc).__name__}: {exc}")
        conn.send(reply)
    conn.close()


@contextlib.contextmanager
def _main_hidden() -> Iterator[None]:
    """Hide the ``__main__`` module from a 'spawn' start: the worker then does not import the
    caller's script (no ``if __name__ == "__main__"`` guard needed, a script never runs twice);
    the jobs only need importable modules."""
    main = sys.modules["__main__"]
    saved = {k: main.__dict__[k] for k in ("__file__", "__spec__") if k in main.__dict__}
    main.__dict__.pop("__file__", None)
    main.__spec__ = None
    try:
        yield
    finally:
        main.__dict__.update(saved)
        if "__spec__" not in saved:
            del main.__spec__


class Worker:
    """One 'spawn'ed worker process running jobs one at a time, in submission order.

    Everything happens in the calling thread, without blocking: :meth:`submit` queues a job and
    sends it when the worker is idle (one job in the pipe at a time, so a send never waits for
    the worker), :meth:`result` collects what has come back. No helper threads: they would
    compete for the GIL with the caller's loop (with a ``ProcessPoolExecutor`` the steps that
    submitted or received a job took 0.7–3 ms). A worker that died fails its jobs.
    """

    def __init__(self) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self.owner = os.getpid()
        self.conn, child = ctx.Pipe(duplex=True)
        self.process = ctx.Process(target=_serve, args=(child,), daemon=True,
                                   name="gp-ctc-reoptimize")
        with _main_hidden():
            self.process.start()
        child.close()
        self.pid: int | None = None  # reported by the worker once it is ready
        self._next = 0
        self._queue: deque[tuple[int, bytes]] = deque()
        self._busy: int | None = None
        self._dropped: set[int] = set()
        self._results: dict[int, tuple[bool, object]] = {}
        self.dead: str | None = None  # why the worker stopped serving

    def submit(self, fn: Callable, arg, send: bool = True) -> int:
        """Queue ``fn(arg)`` (``fn`` picklable by reference, ``arg`` by value; pickled here,
        20–150 µs for a 2R window of 400 points) and, with ``send``, hand it to the worker if it
        is idle (False leaves that to the next :meth:`pump`, so that a control loop can do the
        two in different steps); returns the job's id."""
        job_id, self._next = self._next, self._next + 1
        payload = pickle.dumps((job_id, fn, arg), protocol=pickle.HIGHEST_PROTOCOL)
        self._queue.append((job_id, payload))
        if send:
            self.pump()
        return job_id

    def pump(self) -> None:
        """Take in what the worker has sent and give it the next job if it is idle."""
        if self.dead is None:
            try:
                while self.conn.poll():
                    self._receive(self.conn.recv())
                if self._busy is None and self._queue:
                    self._busy, payload = self._queue.popleft()
                    self.conn.send_bytes(payload)
            except (EOFError, OSError) as exc:
                self._die(f"the worker process stopped ({type(exc).__name__})")
        if self.dead is not None:  # fail what it will never do
            for job_id in [self._busy, *(j for j, _ in self._queue)]:
                if job_id is not None and job_id not in self._dropped:
                    self._results[job_id] = (False, f"RuntimeError: {self.dead}")
            self._busy = None
            self._queue.clear()

    def _receive(self, message: tuple) -> None:
        if message[0] == "ready":
            self.pid = message[1]
            return
        _, job_id, ok, value = message
        job_id = self._busy if job_id is None else job_id  # a job the worker could not read
        self._busy = None
        if job_id in self._dropped:
            self._dropped.discard(job_id)
        else:
            self._results[job_id] = (ok, value)

    def _die(self, why: str) -> None:
        self.dead = why
        with contextlib.suppress(OSError):
            self.conn.close()

    def result(self, job_id: int) -> tuple[bool, object] | None:
        """``(True, value)`` or ``(False, error message)`` once job ``job_id`` is done, else
        None (a result is handed out once)."""
        self.pump()
        return self._results.pop(job_id, None)

    def done(self, job_id: int) -> bool:
        """Whether job ``job_id`` is done (its result waits for :meth:`result`)."""
        self.pump()
        return job_id in self._results

    def wait(self, job_id: int | None = None, timeout: float | None = None) -> bool:
        """Block until job ``job_id`` is done (None: until the worker is ready); returns
        whether it is."""
        import time

        end = None if timeout is None else time.monotonic() + timeout
        while True:
            self.pump()
            if (self.pid is not None if job_id is None else job_id in self._results):
                return True
            if self.dead is not None:
                return job_id is not None and job_id in self._results
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                return False
            with contextlib.suppress(OSError):
                self.conn.poll(left)

    def drop(self, job_id: int) -> None:
        """Forget job ``job_id``: unsent, it is not sent; running, its result is discarded."""
        self._queue = deque((j, p) for j, p in self._queue if j != job_id)
        self._results.pop(job_id, None)
        if self._busy == job_id:
            self._dropped.add(job_id)

    def close(self) -> None:
        """Stop the worker (a running job is finished first, for up to 5 s)."""
        if self.dead is None:
            with contextlib.suppress(OSError):
                self.conn.send_bytes(b"")
        self.process.join(_JOIN_SECONDS)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self._die("the worker was shut down")
        self.pump()


def shared_worker() -> Worker:
    """The process's worker, started on first use (a forked child or a dead worker gets a
    new one)."""
    if _SHARED and (_SHARED[0].owner != os.getpid() or _SHARED[0].dead is not None):
        if _SHARED[0].owner == os.getpid():
            _SHARED[0].close()
        _SHARED.clear()
    if not _SHARED:
        _SHARED.append(Worker())
    return _SHARED[0]


def start_worker(timeout: float | None = 60.0) -> int:
    """Start the shared worker now and wait until it is ready (otherwise the first
    ``background`` submission starts it, inside that update, and its first job waits ~1 s for
    the worker to import its modules: call this before a control loop). Returns its pid.

    Raises:
        TimeoutError: If the worker is not ready within ``timeout`` seconds.
    """
    worker = shared_worker()
    if not worker.wait(None, timeout):
        raise TimeoutError(f"the re-optimisation worker was not ready within {timeout} s")
    return worker.pid


def shutdown_worker() -> None:
    """Stop the shared worker (its jobs fail; the models count them). Runs at exit; a later
    submission starts a new worker."""
    if _SHARED:
        worker = _SHARED.pop()
        if worker.owner == os.getpid():
            worker.close()


atexit.register(shutdown_worker)
