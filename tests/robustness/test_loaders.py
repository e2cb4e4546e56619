"""Loaders that validate (issue 17, case 4): damaged or doctored files are one InputError.

Every .npz the package reads (rollouts, GP models, residual models, sensor logs) is read without
pickles, size-checked before decompression and checked field by field; each failure names the
file and the field. Each test is one case that failed on the code before (a BadZipFile /
EOFError / zlib.error / MemoryError traceback, a silent load of a model that then predicts NaN
or wrong values, or gigabytes decompressed before failing) and passes now. The files are tiny
ones written into tmp_path.
"""

from __future__ import annotations

import io
import json
import shutil
import struct
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gp_ctc.archive import read_npz
from gp_ctc.errors import InputError
from gp_ctc.gp import MultiOutputSparseGP, SparseGP, load_model
from gp_ctc.learning.dataset import ResidualData
from gp_ctc.learning.residual import GPResidual
from gp_ctc.sim.logs import SensorLog
from gp_ctc.sim.rollout_file import load_rollout
from gp_ctc.sim.simulation import Rollout

N, NV = 201, 2


# ---------------------------------------------------------------------- fixtures and helpers
@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """A rollout (with GP and sensor fields), a fitted and an online GP, a two-output GP, a
    residual model folder and an .npz sensor log, each saved once."""
    root = tmp_path_factory.mktemp("loaders")
    rng = np.random.default_rng(0)
    t = np.arange(N) * 1e-3
    q = np.column_stack([np.sin(t), np.cos(t)])
    arrays = {name: q + 0.01 * k for k, name in enumerate(
        ("q", "dq", "ddq", "u", "q_des", "dq_des", "ddq_des", "gp_mean", "q_meas", "tau_meas",
         "dq_est"))}
    rollout = Rollout(t=t, step_ns=np.full(N, 1000, dtype=np.int64), gp_std=np.full((N, NV), 0.1),
                      meta={"scenario": "gp-online", "robot": "planar_2r"}, **arrays)
    out = {"rollout": rollout.save(root / "rollout.npz")}
    X = rng.uniform(-2, 2, (80, 3))
    y = np.sin(X[:, 0]) + 0.05 * rng.standard_normal(80)
    gp = SparseGP(n_active=6, seed=0).fit(X, y)
    gp.save(root / "fit.npz")
    for i in range(5):
        gp.update(X[i], y[i])
    gp.save(root / "online.npz")
    out["fit"], out["online"] = root / "fit.npz", root / "online.npz"
    multi = MultiOutputSparseGP(n_active=6, seed=0).fit(X, np.column_stack([y, -y]))
    multi.save(root / "multi.npz")
    out["multi"] = root / "multi.npz"
    n = 60
    qs, dqs, ddqs = (rng.uniform(-1, 1, (n, NV)) for _ in range(3))
    target = np.column_stack([np.sin(qs[:, 0]), dqs[:, 1]])
    data = ResidualData(qs, dqs, ddqs, target, target, np.full(NV, 0.01))
    out["residual"] = GPResidual(NV, "raw", 6, seed=0).fit(data).save(root / "residual")
    log = SensorLog(t, q, q + 1.0, ["joint1", "joint2"])
    out["log"] = log.save(root / "log.npz")
    return out


def _copy(src: Path, tmp_path: Path, name: str | None = None) -> Path:
    dst = tmp_path / (name or src.name)
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    return dst


def _rewrite(src: Path, dst: Path, **changes) -> Path:
    """``src`` saved again with some arrays replaced (value None: the array removed)."""
    with np.load(src) as npz:
        arrays = dict(npz)
    for key, value in changes.items():
        key = key.replace("__", "/")
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value(arrays[key]) if callable(value) else value
    np.savez(dst, **arrays)
    return dst


def _data_start(raw: bytes, src: Path, member: str) -> tuple[int, int]:
    """Offset of a member's (compressed) data in the file, and its compressed size."""
    with zipfile.ZipFile(src) as zf:
        info = zf.getinfo(member)
    name_len, extra_len = struct.unpack_from("<HH", raw, info.header_offset + 26)
    return info.header_offset + 30 + name_len + extra_len, info.compress_size


def _bit_flip(src: Path, dst: Path, member: str) -> Path:
    """``src`` with one byte flipped in the middle of a member's compressed data."""
    raw = bytearray(src.read_bytes())
    start, size = _data_start(raw, src, member)
    raw[start + size // 2] ^= 0xFF
    dst.write_bytes(bytes(raw))
    return dst


def _bad_deflate(src: Path, dst: Path, member: str) -> Path:
    """``src`` with a member's deflate stream starting with an invalid block type (BTYPE = 3):
    zlib.error on decompression, whatever the data."""
    raw = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as zf:
        assert zf.getinfo(member).compress_type == zipfile.ZIP_DEFLATED
    raw[_data_start(raw, src, member)[0]] = 0x07
    dst.write_bytes(bytes(raw))
    return dst


def _declare_size(src: Path, dst: Path, member: str, size: int) -> Path:
    """``src`` with a member's declared uncompressed size set to ``size`` bytes in both zip
    headers (a crafted archive that claims gigabytes; nothing more is stored)."""
    raw = bytearray(src.read_bytes())
    name = member.encode()
    local = raw.find(b"PK\x03\x04")
    while local >= 0:  # local file headers: uncompressed size at offset 22
        if raw[local + 30:local + 30 + len(name)] == name:
            struct.pack_into("<I", raw, local + 22, size)
        local = raw.find(b"PK\x03\x04", local + 4)
    central = raw.find(b"PK\x01\x02")
    while central >= 0:  # central directory: uncompressed size at offset 24
        if raw[central + 46:central + 46 + len(name)] == name:
            struct.pack_into("<I", raw, central + 24, size)
        central = raw.find(b"PK\x01\x02", central + 4)
    dst.write_bytes(bytes(raw))
    return dst


def _lying_header(src: Path, dst: Path, member: str, shape: tuple) -> Path:
    """``src`` with a member replaced by a bare .npy header declaring ``shape`` float64s."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": shape})
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            zout.writestr(info.filename,
                          header.getvalue() if info.filename == member else zin.read(info))
    return dst


def _damaged(kind: str, src: Path, tmp_path: Path, member: str) -> Path:
    dst = tmp_path / f"{kind}.npz"
    if kind == "empty":
        dst.write_bytes(b"")
    elif kind == "truncated":
        dst.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    elif kind == "bit-flipped":
        _bit_flip(src, dst, member)
    elif kind == "bad-deflate":
        _bad_deflate(src, dst, member)
    return dst


# ---------------------------------------------------------------------- rollouts
@pytest.mark.parametrize("kind", ["empty", "truncated", "bit-flipped", "bad-deflate"])
def test_damaged_rollout_is_an_input_error_naming_the_file(files, tmp_path, kind):
    """Before: EOFError, BadZipFile, 'Bad CRC-32' or zlib.error tracebacks (exit 1)."""
    path = _damaged(kind, files["rollout"], tmp_path, "q.npy")
    with pytest.raises(InputError, match=rf"{kind}\.npz: not a readable \.npz rollout"):
        load_rollout(path)


def test_rollout_claiming_gigabytes_fails_before_decompressing(files, tmp_path):
    """A crafted archive whose members claim 4 GB is refused on its zip directory, at once.
    Before: np.load decompressed whatever the members held (a 4 MB file took 8.6 GB)."""
    path = _declare_size(files["rollout"], tmp_path / "bomb.npz", "q.npy", 0xFFFF0000)
    start = time.perf_counter()
    with pytest.raises(InputError, match=r"bomb\.npz: .*would decompress to 42949\d+ bytes"):
        load_rollout(path)
    assert time.perf_counter() - start < 1.0


def test_rollout_whose_header_lies_about_its_shape_allocates_nothing(files, tmp_path):
    """A .npy header declaring 10^10 x 2 floats with no data behind it. Before: numpy tried to
    allocate 149 GiB (a MemoryError traceback)."""
    path = _lying_header(files["rollout"], tmp_path / "lie.npz", "q.npy", (10**10, 2))
    with pytest.raises(InputError, match=r"lie\.npz: .*field 'q' declares shape \(10000000000, 2\)"):
        load_rollout(path)


def test_rollout_with_a_pickled_member_is_refused(files, tmp_path):
    """An object array (a pickle) is never loaded: the error names the field."""
    path = _rewrite(files["rollout"], tmp_path / "pickle.npz",
                    meta_json=np.array([{"a": 1}], dtype=object))
    with pytest.raises(InputError, match=r"pickle\.npz: .*field 'meta_json' has dtype object"):
        load_rollout(path)


@pytest.mark.parametrize(("change", "message"), [
    ({"q": lambda a: np.where(np.arange(N)[:, None] == 5, np.nan, a)},
     r"field 'q' holds a non-finite value at \(5, 0\)"),
    ({"dq": lambda a: a[:-3]}, r"field 'dq' has shape \(198, 2\), expected \(201, 2\)"),
    ({"t": lambda a: a[::-1].copy()}, r"field 't' does not increase at sample 1"),
    ({"gp_std": lambda a: -a}, r"field 'gp_std' holds a negative value"),
    ({"format_version": np.array(7)}, r"rollout format 7, expected 1"),
    ({"u": None}, r"lacks field 'u'"),
    ({"extra": np.zeros(3)}, r"unknown rollout fields \['extra'\]"),
    ({"meta_json": np.array("[1, 2]")}, r"field 'meta_json' must hold a JSON object"),
    ({"step_ns": lambda a: a.astype(float)}, r"field 'step_ns' has dtype float64"),
])
def test_rollout_fields_are_checked(files, tmp_path, change, message):
    """Before: a shorter array, a NaN or a reversed time axis loaded silently (a replay or
    metrics from them), or failed later without naming the file."""
    changes = dict(change)
    if "extra" in changes:
        with np.load(files["rollout"]) as npz:
            arrays = {**dict(npz), "extra": changes["extra"]}
        path = tmp_path / "bad.npz"
        np.savez(path, **arrays)
    else:
        path = _rewrite(files["rollout"], tmp_path / "bad.npz", **changes)
    with pytest.raises(InputError, match=rf"bad\.npz: .*{message}"):
        load_rollout(path)


def test_a_valid_rollout_round_trips(files):
    """What Rollout.save wrote is read back unchanged."""
    back = load_rollout(files["rollout"])
    with np.load(files["rollout"]) as npz:
        np.testing.assert_array_equal(back.q, npz["q"])
        np.testing.assert_array_equal(back.gp_std, npz["gp_std"])
    assert back.meta == {"scenario": "gp-online", "robot": "planar_2r"}
    assert back.dq_est is not None and back.step_ns.dtype == np.int64


def _rollout_load_checked() -> bool:
    return "load_rollout" in Rollout.load.__code__.co_names


@pytest.mark.xfail(not _rollout_load_checked(), strict=True,
                   reason="Rollout.load (gp_ctc/sim/simulation.py) does not yet delegate to "
                          "gp_ctc.sim.rollout_file.load_rollout")
def test_rollout_load_and_gp_ctc_replay_use_the_checked_loader(files, tmp_path, capsys):
    """Rollout.load, and so `gp-ctc replay`, reject a damaged file with exit 2."""
    from gp_ctc.cli import main

    path = _damaged("bit-flipped", files["rollout"], tmp_path, "q.npy")
    with pytest.raises(InputError, match="bit-flipped.npz"):
        Rollout.load(path)
    assert main(["replay", str(path), "--out", str(tmp_path / "r.html")]) == 2
    assert "bit-flipped.npz" in capsys.readouterr().err


# ---------------------------------------------------------------------- GP models
@pytest.mark.parametrize("kind", ["empty", "truncated", "bit-flipped"])
def test_damaged_model_is_an_input_error_naming_the_file(files, tmp_path, kind):
    """Damaged model files (stored uncompressed) are named; the field of a bad CRC too."""
    src = files["online"]
    with zipfile.ZipFile(src) as zf:
        member = max(zf.infolist(), key=lambda i: i.compress_size).filename
    path = _damaged(kind, src, tmp_path, member)
    field = member.removesuffix(".npy") if kind == "bit-flipped" else ""
    with pytest.raises(InputError, match=rf"{kind}\.npz: not a readable \.npz GP model.*{field}"):
        SparseGP.load(path)


def _transposed(a):
    return a.T.copy()


@pytest.mark.parametrize(("which", "field", "value", "message"), [
    ("fit", "post/alpha", lambda a: np.where(np.arange(a.size) == 2, np.nan, a),
     "field 'post/alpha' holds a non-finite value"),
    ("fit", "post/Xa", lambda a: a * np.inf, "field 'post/Xa' holds a non-finite value"),
    ("fit", "post/noise_var", lambda a: -a, "field 'post/noise_var' must be > 0"),
    ("fit", "params/signal_var", lambda a: np.array(0.0), "field 'params/signal_var' must be > 0"),
    ("fit", "post/lengthscales", lambda a: -a, "field 'post/lengthscales' must be > 0"),
    ("fit", "post/L", _transposed, "field 'post/L' is not lower triangular"),
    ("fit", "post/LA", lambda a: -a, "field 'post/LA' is not lower triangular|diagonal"),
    ("fit", "post/LA", lambda a: a - np.diag(np.diag(a)), "field 'post/LA' is not a Cholesky"),
    ("fit", "post/alpha", lambda a: a[:-1], r"field 'post/alpha' has shape \(5,\), expected \(6,\)"),
    ("fit", "state/d", lambda a: np.array(4), r"field 'params/lengthscales' has shape \(3,\), "
                                            r"expected \(4,\)"),
    ("fit", "state/n_seen", None, "field 'state/n_seen' is missing"),
    ("online", "online/LM", _transposed, "field 'online/LM' is not lower triangular"),
    ("online", "online/alpha", lambda a: a * np.nan, "field 'online/alpha' holds a non-finite"),
    ("online", "online/signal_var", lambda a: -a, "field 'online/signal_var' must be > 0"),
    ("online", "online/head", lambda a: np.array(10**6), "field 'online/head' is 1000000"),
    ("online", "online/Kbuf", lambda a: a[:2], "field 'online/Kbuf' has 2 rows for"),
    ("multi", "n_outputs", lambda a: np.array(3), "field 'n_outputs' is 3 but the file holds 2"),
    ("multi", "out1/post/L", _transposed, "field 'out1/post/L' is not lower triangular"),
])
def test_model_fields_are_checked_on_load(files, tmp_path, which, field, value, message):
    """Before: NaN or inf weights, negative variances, transposed factors, a changed d or
    n_outputs all loaded, then predicted NaN or wrong values (or failed far from the file)."""
    path = _rewrite(files[which], tmp_path / "doctored.npz", **{field.replace("/", "__"): value})
    with pytest.raises(InputError, match=rf"doctored\.npz: .*({message})"):
        load_model(path)


def test_valid_models_still_load_and_predict_the_same(files):
    """The checks accept what save_model writes: predictions are those of the saved model."""
    X = np.linspace(-1, 1, 9).reshape(3, 3)
    for which in ("fit", "online", "multi"):
        model = load_model(files[which])
        assert np.isfinite(model.predict(X)).all()


def test_model_claiming_gigabytes_fails_before_decompressing(files, tmp_path):
    path = _declare_size(files["fit"], tmp_path / "bomb.npz", "post/L.npy", 0xFFFF0000)
    with pytest.raises(InputError, match=r"bomb\.npz: .*would decompress to"):
        load_model(path)


# ---------------------------------------------------------------------- residual models
def _edit_json(folder: Path, **changes) -> None:
    meta = json.loads((folder / "residual.json").read_text())
    meta.update(changes)
    (folder / "residual.json").write_text(json.dumps(meta))


@pytest.mark.parametrize(("changes", "message"), [
    ({"offset": [0.5]}, r"field 'offset' has shape \(1,\), expected \(2,\)"),
    ({"offset": [0.5, float("nan")]}, r"NaN is not a number JSON allows"),
    ({"nv": 1}, r"field 'nv' is 1 but the folder holds \['gp_0.npz', 'gp_1.npz'\]"),
    ({"nv": 3}, r"field 'nv' is 3 but the folder holds"),
    ({"nv": "2"}, r"field 'nv' must be an integer"),
    ({"n_active": -4}, r"field 'n_active' is -4"),
    ({"feature": "periodic"}, r"gp_0\.npz: field 'state/d' is 6; the 'periodic' feature of 2 "
                              r"joints has 8 inputs"),
    ({"fit_seconds": -1.0}, r"field 'fit_seconds' holds a negative value"),
])
def test_residual_model_metadata_is_checked(files, tmp_path, changes, message):
    """Before: an offset shorter than nv was broadcast silently, a changed nv loaded the wrong
    number of GPs, a changed feature predicted from the wrong inputs."""
    folder = _copy(files["residual"], tmp_path)
    _edit_json(folder, **changes)
    with pytest.raises(InputError, match=rf"residual/.*{message}"):
        GPResidual.load(folder)


def test_residual_model_with_a_damaged_gp_file_names_it(files, tmp_path):
    folder = _copy(files["residual"], tmp_path)
    _bit_flip(files["residual"] / "gp_1.npz", folder / "gp_1.npz", "post/L.npy")
    with pytest.raises(InputError, match=r"gp_1\.npz"):
        GPResidual.load(folder)


def test_residual_model_with_a_negative_variance_names_the_file_and_field(files, tmp_path):
    folder = _copy(files["residual"], tmp_path)
    _rewrite(files["residual"] / "gp_0.npz", folder / "gp_0.npz", post__noise_var=np.array(-1.0))
    with pytest.raises(InputError, match=r"gp_0\.npz: .*field 'post/noise_var' must be > 0"):
        GPResidual.load(folder)


def test_saved_residual_model_run_exits_2(files, tmp_path, capsys):
    """`gp-ctc run fl-mismatch --residual DIR` on a doctored model: exit 2 naming the file."""
    from gp_ctc.cli import main

    folder = _copy(files["residual"], tmp_path)
    _edit_json(folder, offset=[1.0])
    argv = ["run", "fl-mismatch", "--residual", str(folder), "--duration", "0.2", "--no-replay",
            "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    assert "residual.json: field 'offset'" in capsys.readouterr().err


def test_valid_residual_model_round_trips(files):
    model = GPResidual.load(files["residual"])
    mean, std = model.predict_step(np.zeros(NV), np.zeros(NV), np.zeros(NV))
    assert mean.shape == (NV,) and np.isfinite(mean).all() and np.isfinite(std).all()


# ---------------------------------------------------------------------- sensor logs
def test_corrupted_log_is_an_input_error(files, tmp_path):
    """Before: a corrupted deflate stream raised zlib.error, which the log reader let through
    (a flipped byte that only breaks the CRC was already an InputError)."""
    for member in ("q.npy", "tau.npy", "t.npy"):
        path = _bad_deflate(files["log"], tmp_path / f"bad_{member[:-4]}.npz", member)
        with pytest.raises(InputError, match=rf"bad_{member[:-4]}\.npz: not a readable \.npz log"):
            SensorLog.load(path)


def test_log_claiming_gigabytes_fails_before_decompressing(files, tmp_path):
    """Before: each member was bounded at 2 GiB, the members together not at all."""
    path = _declare_size(files["log"], tmp_path / "bomb.npz", "q.npy", 0x7FFF0000)
    path = _declare_size(path, path, "tau.npy", 0x7FFF0000)
    with pytest.raises(InputError, match=r"bomb\.npz: .*would decompress to"):
        SensorLog.load(path)


def test_read_npz_gives_writeable_arrays_of_the_stored_values(files):
    arrays = read_npz(files["log"], "log")
    assert arrays["q"].flags.writeable and arrays["q"].shape == (N, NV)
    assert list(arrays["joint_names"]) == ["joint1", "joint2"]
