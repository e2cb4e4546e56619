"""Result files and run folders written whole or not at all.

A file: a temporary file in the same folder, then a rename (:func:`atomic_output`). A run
folder (:func:`run_folder`): a lock beside it, a fresh temporary sibling folder the run writes
into, then a rename that replaces the previous run as a whole. Nothing of two runs mixes, nothing
of a previous run survives, and what a killed run leaves behind is removed by the next run into
the same folder.

Names beside an output folder ``OUT`` (all hidden, in OUT's parent):

* ``.OUT.lock``: the lock (``fcntl.flock``, released by the kernel when its holder dies; it holds
  the holder's pid, host and start time for the refusal message);
* ``.OUT.tmp-<pid>-<hex>``: the folder a run is writing;
* ``.OUT.old-<pid>-<hex>``: the previous run, for the instant between the two renames.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import secrets
import shutil
import socket
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError

__all__ = ["atomic_output", "check_output_folder", "folder_lock", "remove_leftovers", "run_folder",
           "write_text_atomic"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``.

    The folder is created if needed; on an exception the temporary file is removed and
    ``path`` is left as it was. The file gets the usual permissions (0666 less the umask),
    not the private ones of a temporary file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 text to ``path`` atomically; returns the path."""
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def check_output_folder(out: str | os.PathLike, flag: str = "--out") -> Path:
    """``out`` resolved (absolute, symlinks followed), its parent created; an :class:`InputError`
    naming ``flag`` and the folder if ``out`` is a file or it or its parent is read-only."""
    out = Path(out).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise InputError(f"{flag} {out}: is a file, not a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{flag} {out}: cannot create its parent folder: {exc.strerror or exc}") from exc
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {out}: its parent folder {out.parent} is read-only")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {out}: the folder is read-only")
    return out


def _lock_path(out: Path) -> Path:
    return out.parent / f".{out.name}.lock"


def _holder(path: Path) -> str:
    """'pid N on HOST since TIME' from a lock file (its holder may not have written it yet)."""
    for _ in range(20):
        try:
            info = json.loads(path.read_text(encoding="utf-8"))
            return f"pid {info['pid']} on {info['host']} since {info['started']}"
        except (OSError, ValueError, KeyError, TypeError):
            time.sleep(0.01)
    return "pid unknown"


@contextmanager
def folder_lock(out: str | os.PathLike, flag: str = "--out") -> Iterator[Path]:
    """Hold the lock of output folder ``out`` (the file ``.OUT.lock`` beside it) for the block.

    A second holder, in this process or another, gets an :class:`InputError` naming ``flag``, the
    folder and the holder's pid. The kernel releases the lock when its holder dies (even by
    SIGKILL), so a lock left by a dead run is simply taken over. Yields the resolved ``out``.
    """
    out = check_output_folder(out, flag)
    path = _lock_path(out)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise InputError(f"{flag} {out}: cannot create the lock {path}: "
                             f"{exc.strerror or exc}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(f"{flag} {out}: another gp_ctc run is writing this folder "
                             f"({_holder(path)}; lock {path})") from None
        try:  # its previous holder may have unlinked the file between our open and flock
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    stamp = {"pid": os.getpid(), "host": socket.gethostname(),
             "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    os.ftruncate(fd, 0)
    os.write(fd, json.dumps(stamp).encode())
    try:
        yield out
    finally:
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass
        os.close(fd)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_leftovers(out: str | os.PathLike) -> list[Path]:
    """Remove the temporary folders of runs into ``out`` whose process is dead (killed runs); a
    previous run moved aside by a run killed between its two renames is moved back instead.

    Call it holding :func:`folder_lock`. Returns the folders removed.
    """
    out = Path(out)
    pattern = re.compile(rf"^\.{re.escape(out.name)}\.(tmp|old)-(\d+)-[0-9a-f]+$")
    removed = []
    for entry in sorted(out.parent.iterdir()) if out.parent.is_dir() else ():
        match = pattern.match(entry.name)
        if not (match and entry.is_dir() and not entry.is_symlink()) or _alive(int(match[2])):
            continue
        if match[1] == "old" and not out.exists():  # killed between the two renames: restore
            os.rename(entry, out)
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


def _sibling(out: Path, kind: str) -> Path:
    return out.parent / f".{out.name}.{kind}-{os.getpid()}-{secrets.token_hex(4)}"


def _replace_folder(new: Path, out: Path, old: Path) -> None:
    """Put the finished folder ``new`` at ``out``: a previous ``out`` is renamed to ``old``
    (a sibling), then removed, so ``out`` holds one whole version at every instant but the one
    between the two renames."""
    if out.is_dir():
        shutil.rmtree(old, ignore_errors=True)
        os.rename(out, old)
        os.rename(new, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(new, out)


@contextmanager
def run_folder(
    out: str | os.PathLike,
    is_previous_run: Callable[[Path], bool],
    flag: str = "--out",
) -> Iterator[tuple[Path, Path]]:
    """Write a run folder whole: yields ``(tmp, out)``, the folder to write and where it will be.

    Holds :func:`folder_lock` on ``out`` for the block and removes the leftovers of killed runs
    first. ``out`` must be absent, empty, or a previous run (``is_previous_run(out)`` true):
    anything else is an :class:`InputError` naming ``flag`` and the folder, before any work. On
    success ``tmp`` replaces ``out`` as a whole (two renames); on an exception ``tmp`` is removed
    and ``out`` is left as it was.
    """
    with folder_lock(out, flag) as out:
        remove_leftovers(out)
        if out.is_dir() and any(out.iterdir()) and not is_previous_run(out):
            names = sorted(p.name for p in out.iterdir())
            shown = ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")
            raise InputError(f"{flag} {out}: the folder holds files that are not a gp_ctc run "
                             f"({shown}); give another {flag} or empty it")
        tmp = _sibling(out, "tmp")
        try:
            tmp.mkdir(mode=0o777 & ~_umask())
        except OSError as exc:
            raise InputError(f"{flag} {out}: cannot create {tmp}: {exc.strerror or exc}") from exc
        try:
            yield tmp, out
            _replace_folder(tmp, out, _sibling(out, "old"))
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
