"""Reading the package's own files safely: ``.npz`` archives and JSON, bounded and checked.

Every ``.npz`` the package reads (rollouts, GP models, sensor logs) goes through
:func:`read_npz`: no pickles, the zip directory's declared sizes summed against a limit before
anything is decompressed, each member's ``.npy`` header checked against its declared size
before its array is allocated, and every failure of the zip, zlib or ``.npy`` layers (a
truncated, empty or bit-flipped file) turned into one :class:`~gp_ctc.errors.InputError`
naming the file and the member. :func:`read_json` does the same for JSON (no NaN or Infinity
constants). The ``check_*`` helpers raise an InputError naming the file and the field.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = [
    "MAX_JSON_BYTES",
    "MAX_NPZ_BYTES",
    "check_array",
    "check_factor",
    "check_int",
    "check_positive",
    "read_json",
    "read_npz",
]

MAX_NPZ_BYTES = 512 * 2**20
"""Default bound on the summed uncompressed size of an ``.npz`` archive's members [bytes]."""

MAX_JSON_BYTES = 16 * 2**20
"""Default bound on the size of a JSON file the package reads [bytes]."""

_MAX_MEMBERS = 4096
_KINDS = "biufUS"  # bool, integers, floats, unicode and byte strings: never objects or records
_DAMAGED = (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError,
            NotImplementedError, UnicodeDecodeError, OverflowError, SyntaxError)


def read_npz(path: str | os.PathLike, what: str = "archive",
             max_bytes: int = MAX_NPZ_BYTES) -> dict[str, np.ndarray]:
    """All arrays of an ``.npz`` file, each read after its size has been checked.

    Args:
        path: The file.
        what: What the file should be (``rollout``, ``GP model``, ...), for messages.
        max_bytes: Bound on the members' summed uncompressed sizes [bytes], checked on the
            zip directory before any member is decompressed.

    Returns:
        Member name (without ``.npy``) → array (writeable, float/int/bool/str only).

    Raises:
        InputError: naming the file (and the member) for a missing, empty, truncated,
            corrupted, oversized or pickled file.
    """
    path = Path(path)
    bad = f"{path}: not a readable .npz {what}"
    if not path.is_file():
        raise InputError(f"{path}: no such {what} file")
    if path.stat().st_size == 0:
        raise InputError(f"{bad}: the file is empty")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if len(infos) > _MAX_MEMBERS:
                raise InputError(f"{bad}: {len(infos)} members, more than a {what} holds")
            total = sum(info.file_size for info in infos)
            if total > max_bytes:
                raise InputError(f"{bad}: its members would decompress to {total} bytes, more "
                                 f"than the {max_bytes} bytes a {what} may hold")
            return {_name(info): _read_member(zf, info, bad) for info in infos}
    except InputError:
        raise
    except _DAMAGED as exc:
        raise InputError(f"{bad}: {type(exc).__name__}: {exc}") from exc


def _name(info: zipfile.ZipInfo) -> str:
    return info.filename.removesuffix(".npy")


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, bad: str) -> np.ndarray:
    """One member's array; its header's shape and dtype checked against the declared size
    (``bad`` starts the messages: the file and what it should be)."""
    name = _name(info)
    fmt = np.lib.format
    try:
        with zf.open(info) as fh:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(fh)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = fmt.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unknown .npy version {version}")
            if dtype.kind not in _KINDS or dtype.hasobject or dtype.fields is not None:
                raise InputError(f"{bad}: field '{name}' has dtype {dtype}: not plain numbers or "
                                 "text (pickled objects are never loaded)")
            count = int(np.prod(shape, dtype=object))
            nbytes = count * dtype.itemsize
            if nbytes > info.file_size:
                raise InputError(f"{bad}: field '{name}' declares shape {shape} ({nbytes} bytes) "
                                 f"but its member holds {info.file_size} bytes")
            buf = bytearray(nbytes)
            got = fh.readinto(buf) if nbytes else 0
            while got < nbytes:
                more = fh.readinto(memoryview(buf)[got:])
                if not more:
                    raise EOFError(f"field '{name}' is truncated: {got} of {nbytes} bytes")
                got += more
            fh.read()  # to the end of the member, so that the CRC is checked
    except InputError:
        raise
    except _DAMAGED as exc:
        raise InputError(f"{bad}: field '{name}' is damaged: {type(exc).__name__}: {exc}") from exc
    arr = np.frombuffer(buf, dtype=dtype, count=count)
    return arr.reshape(shape, order="F" if fortran else "C")


def read_json(path: str | os.PathLike, what: str = "JSON",
              max_bytes: int = MAX_JSON_BYTES) -> object:
    """A JSON file's value, size-checked first; NaN and Infinity are rejected.

    Raises:
        InputError: naming the file for a missing, oversized, non-UTF-8 or malformed file.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise InputError(f"{path}: {size} bytes, more than the {max_bytes} bytes a {what} "
                             "file may hold")
        text = path.read_text(encoding="utf-8")
    except InputError:
        raise
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read {what}: {exc}") from exc

    def constant(name: str):
        raise ValueError(f"{name} is not a number JSON allows")

    try:
        return json.loads(text, parse_constant=constant)
    except (ValueError, RecursionError) as exc:
        raise InputError(f"{path}: not a valid {what} file: {exc}") from exc


# ---------------------------------------------------------------------- field checks
def check_array(where: str, name: str, value, shape: tuple | None = None, kind: str = "f",
                finite: bool = True, nonnegative: bool = False) -> np.ndarray:
    """``value`` as an array of the given shape (None: any size along that axis) and kind.

    Args:
        where: The file, for messages.
        name: The field, for messages.
        value: The stored value.
        shape: Expected shape; an entry None matches any size; None matches any shape.
        kind: ``f`` (float64; ints accepted), ``i`` (int64), ``b`` (bool).
        finite: Reject NaN and inf (floats).
        nonnegative: Reject negative entries.

    Raises:
        InputError: naming ``where`` and ``name``.
    """
    arr = np.asarray(value)
    allowed = {"f": "fiub", "i": "iu", "b": "b"}[kind]
    if arr.dtype.kind not in allowed:
        raise InputError(f"{where}: field '{name}' has dtype {arr.dtype}, expected "
                         f"{ {'f': 'numbers', 'i': 'integers', 'b': 'booleans'}[kind]}")
    if shape is not None and (arr.ndim != len(shape) or any(
            s is not None and a != s for a, s in zip(arr.shape, shape, strict=True))):
        want = str(tuple("n" if s is None else s for s in shape)).replace("'", "")
        raise InputError(f"{where}: field '{name}' has shape {arr.shape}, expected {want}")
    arr = arr.astype({"f": np.float64, "i": np.int64, "b": bool}[kind], copy=False)
    if finite and kind == "f" and not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))
        at = f" at {tuple(int(i) for i in bad[0])}" if arr.ndim else ""
        raise InputError(f"{where}: field '{name}' holds a non-finite value{at}")
    if nonnegative and arr.size and arr.min() < 0:
        raise InputError(f"{where}: field '{name}' holds a negative value ({float(arr.min())!r})")
    return arr


def check_positive(where: str, name: str, value, shape: tuple | None = ()) -> np.ndarray:
    """A finite float array whose entries are all > 0 (variances, lengthscales)."""
    arr = check_array(where, name, value, shape)
    if arr.size and not (arr > 0).all():
        raise InputError(f"{where}: field '{name}' must be > 0, got {float(arr.min())!r}")
    return arr


def check_int(where: str, name: str, value, low: int | None = None, high: int | None = None) -> int:
    """A scalar integer in [low, high]."""
    arr = np.asarray(value)
    if arr.ndim != 0 or arr.dtype.kind not in "iu" or isinstance(value, bool):
        raise InputError(f"{where}: field '{name}' must be an integer, got {value!r}")
    n = int(arr)
    if (low is not None and n < low) or (high is not None and n > high):
        raise InputError(f"{where}: field '{name}' is {n}, outside [{low}, {high}]")
    return n


def check_factor(where: str, name: str, value, m: int) -> np.ndarray:
    """A Cholesky factor: finite, (m, m), lower triangular with a positive diagonal."""
    L = check_array(where, name, value, (m, m))
    if m and np.any(np.triu(L, 1)):
        raise InputError(f"{where}: field '{name}' is not lower triangular (a transposed factor?)")
    if m and not (np.diag(L) > 0).all():
        raise InputError(f"{where}: field '{name}' is not a Cholesky factor: its diagonal has "
                         f"{float(np.diag(L).min())!r}")
    return L
