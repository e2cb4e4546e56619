"""URDF checks (issue 17, cases 3 and 6): numbers, limits, joint types, mesh paths, odd names.

Each test is one case that failed on the code before: a NaN in an <inertial><origin> passed
validation (Pinocchio dropped the inertial: a massless link, exit 0); NaN or inf elsewhere,
inverted limits, floating / planar joints gave a bare Pinocchio or numpy message
without the joint; a relative mesh path that exists was "not found"; a joint named with `$`
crashed the tracking figure (matplotlib mathtext). All files are variants of the 2R arm's URDF
written into tmp_path.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from gp_ctc.arms.planar_2r import NOMINAL_URDF
from gp_ctc.arms.robot import RobotModel
from gp_ctc.arms.urdf_tools import URDFError, validate_urdf
from gp_ctc.report.plots import plot_tracking
from gp_ctc.sim.simulation import Rollout

TEXT = NOMINAL_URDF.read_text()
INERTIAL_ORIGIN = '<origin xyz="1 0 0" rpy="0 0 0"/>\n      <mass'
STL = ("solid tip\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\n"
       "vertex 0 0.1 0\nendloop\nendfacet\nendsolid tip\n")


def _write(tmp_path, old, new, count=1, name="arm.urdf"):
    assert old in TEXT
    path = tmp_path / name
    path.write_text(TEXT.replace(old, new, count))
    return path


@pytest.mark.parametrize(("old", "new", "message"), [
    (INERTIAL_ORIGIN, INERTIAL_ORIGIN.replace('"1 0 0"', '"nan 0 0"'),
     r"link 'link1': <inertial><origin xyz='nan 0 0'>: not a finite number"),
    (INERTIAL_ORIGIN, INERTIAL_ORIGIN.replace('rpy="0 0 0"', 'rpy="0 inf 0"'),
     r"link 'link1': <inertial><origin rpy='0 inf 0'>"),
    ('<origin xyz="2 0 0" rpy="0 0 0"/>', '<origin xyz="inf 0 0" rpy="0 0 0"/>',
     r"joint 'joint2': <origin xyz='inf 0 0'>"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 NaN"/>', r"joint 'joint1': <axis xyz='0 0 NaN'>"),
    ('lower="-14" upper="14"', 'lower="-14" upper="1e999"', r"joint 'joint1': <limit upper='1e999'>"),
    ('effort="10000"', 'effort="nan"', r"joint 'joint1': <limit effort='nan'>"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/><dynamics damping="nan" friction="0"/>',
     r"joint 'joint1': <dynamics damping='nan'>"),
    ('<mass value="1"/>', '<mass value="inf"/>', r"link 'link1': <inertial><mass value='inf'>"),
    ('iyy="0.3333333333333333"', 'iyy="nan"', r"link 'link1': <inertial><inertia iyy='nan'>"),
    ('<cylinder radius="0.05" length="2"/>', '<cylinder radius="nan" length="2"/>',
     r"link 'link1': <visual><geometry><cylinder radius='nan'>"),
])
def test_non_finite_numbers_are_named_with_file_element_and_owner(tmp_path, old, new, message):
    path = _write(tmp_path, old, new)
    with pytest.raises(URDFError, match=rf"arm\.urdf: {message}"):
        validate_urdf(path)
    with pytest.raises(URDFError, match=r"arm\.urdf"):
        RobotModel.from_urdf(path)


def test_nan_inertial_origin_no_longer_runs_with_a_massless_link(tmp_path, capsys):
    """Before: `gp-ctc run` exited 0 on an arm whose link1 Pinocchio had made massless."""
    from gp_ctc.cli import main

    path = _write(tmp_path, INERTIAL_ORIGIN, INERTIAL_ORIGIN.replace('"1 0 0"', '"nan 0 0"'))
    argv = ["run", "fl-ideal", "--urdf", str(path), "--duration", "0.2", "--no-replay",
            "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    assert "link 'link1': <inertial><origin xyz='nan 0 0'>" in capsys.readouterr().err


def test_inverted_limits_are_named(tmp_path):
    """Before: loaded (the arm's limits inverted) without a word."""
    path = _write(tmp_path, 'lower="-14" upper="14"', 'lower="14" upper="-14"')
    with pytest.raises(URDFError, match=r"arm\.urdf: joint 'joint1' <limit> has lower=14 > upper=-14"):
        RobotModel.from_urdf(path)


@pytest.mark.parametrize(("kind", "message"), [
    ("floating", r"joint 'joint1' is a floating joint \(nq=7, nv=6\): a fixed-base arm"),
    ("planar", r"joint 'joint1' is a planar joint \(nq=4, nv=3\): a fixed-base arm"),
])
def test_unsupported_joint_types_are_named(tmp_path, kind, message):
    """Before: 'operands could not be broadcast together with shapes (7,) (8,) (8,)', exit 1."""
    path = _write(tmp_path, 'name="joint1" type="revolute"', f'name="joint1" type="{kind}"')
    with pytest.raises(URDFError, match=rf"arm\.urdf: {message}"):
        RobotModel.from_urdf(path)


def test_continuous_joints_load_as_revolute_with_the_same_dynamics(tmp_path):
    """Before: 'is a continuous joint (nq=2, nv=1): not supported yet' (the Bravo 7 of
    example-robot-data did not load). Now a continuous joint, with a <limit> or none (no
    effort or velocity limit then), is a revolute joint with limits of one turn either way: one
    coordinate per joint, and the mass matrix, gravity and Coriolis terms of the arm with
    revolute joints at any angle (Pinocchio's own cos/sin model agrees at 1e-12)."""
    limited = _write(tmp_path, 'name="joint1" type="revolute"', 'name="joint1" type="continuous"',
                     name="limited.urdf")
    text = TEXT.replace('type="revolute"', 'type="continuous"')
    bare = tmp_path / "bare.urdf"
    bare.write_text(text.replace('<limit lower="-14" upper="14" effort="10000" velocity="100"/>', ""))
    ref = RobotModel.from_urdf(NOMINAL_URDF)
    unbounded = pin.buildModelFromUrdf(str(bare))  # Pinocchio's cos/sin joints
    data = unbounded.createData()
    rng = np.random.default_rng(0)
    for path in (limited, bare):
        arm = RobotModel.from_urdf(path)
        assert arm.nq == arm.nv == 2 and arm.joint_names == ref.joint_names
        np.testing.assert_allclose(arm.upper_limits[: 1 if path is limited else 2], 2 * np.pi)
        if path is bare:
            assert np.all(np.array(arm.model.effortLimit) == 0)  # none: no saturation
        for _ in range(5):
            q, dq = rng.uniform(-9, 9, 2), rng.normal(size=2)
            np.testing.assert_allclose(arm.mass_matrix(q), ref.mass_matrix(q), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(arm.coriolis(q, dq), ref.coriolis(q, dq), rtol=1e-12, atol=1e-12)
            q_cs = np.ravel(np.column_stack([np.cos(q), np.sin(q)]))
            np.testing.assert_allclose(arm.gravity(q), pin.computeGeneralizedGravity(unbounded, data, q_cs),
                                       rtol=1e-12, atol=1e-12)


def test_a_run_on_an_arm_with_continuous_joints(tmp_path):
    """`gp-ctc run fl-mismatch --urdf` with every joint continuous runs like the revolute arm."""
    from gp_ctc.cli import main

    path = tmp_path / "continuous.urdf"
    path.write_text(TEXT.replace('type="revolute"', 'type="continuous"'))
    out = tmp_path / "out"
    assert main(["run", "fl-mismatch", "--urdf", str(path), "--duration", "0.5", "--no-replay",
                 "--out", str(out)]) == 0
    assert (out / "metrics.json").is_file()


def test_relative_mesh_path_is_resolved_against_the_urdf_folder(tmp_path, monkeypatch):
    """Before: validation found meshes/tip.stl but Pinocchio, looking from the current folder,
    reported it as not found. Now it is found from any working folder."""
    (tmp_path / "arm" / "meshes").mkdir(parents=True)
    (tmp_path / "arm" / "meshes" / "tip.stl").write_text(STL)
    path = _write(tmp_path / "arm", '<sphere radius="0.07"/>', '<mesh filename="meshes/tip.stl"/>')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    arm = RobotModel.from_urdf(path)
    meshes = [g.meshPath for g in arm.visual_model.geometryObjects if g.meshPath.endswith(".stl")]
    assert meshes == [str((tmp_path / "arm" / "meshes" / "tip.stl").resolve())]


def test_a_missing_relative_mesh_is_still_named(tmp_path):
    path = _write(tmp_path, '<sphere radius="0.07"/>', '<mesh filename="meshes/none.stl"/>')
    with pytest.raises(URDFError, match=r"arm\.urdf: link 'ee' visual mesh 'meshes/none.stl' not found"):
        RobotModel.from_urdf(path)


def test_dollar_signs_in_names_are_drawn_as_written(tmp_path):
    """Names matplotlib would read as mathtext (`$\\joint$1`) are escaped in the figure.
    Before: 'ValueError: \\joint' from the figure, after the simulation, exit 1."""
    path = tmp_path / "dollar.urdf"
    path.write_text(TEXT.replace('"joint1"', '"$\\joint$1"').replace('"joint2"', '"cost$2"')
                    .replace('name="planar_2r"', 'name="arm$^$"'))
    arm = RobotModel.from_urdf(path)
    assert arm.joint_names == ["$\\joint$1", "cost$2"] and arm.name == "arm$^$"
    t = np.arange(5) * 1e-3
    zeros = np.zeros((5, 2))
    rollout = Rollout(t, zeros, zeros, zeros, zeros, zeros + 0.1, zeros, zeros,
                      np.zeros(5, dtype=np.int64))
    out = plot_tracking(rollout, tmp_path / "fig.png", f"fl-ideal · {arm.name}",
                        joint_names=arm.joint_names)
    assert out.stat().st_size > 0
    one = Rollout(t, zeros[:, :1], *(zeros[:, :1],) * 6, np.zeros(5, dtype=np.int64))
    plot_tracking(one, tmp_path / "one.png", "$x", joint_names=["$\\a$"])  # one column
