"""Any URDF arm: example-robot-data arms and users' files through the same pipeline."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gp_ctc.arms.pairs import load_arm_pair, reference_trajectory, training_box, unseen_trajectory
from gp_ctc.arms.planar_2r import NOMINAL_SOURCE, NOMINAL_URDF
from gp_ctc.arms.robot import RobotModel
from gp_ctc.arms.sources import ArmSource
from gp_ctc.cli import main
from gp_ctc.scenarios import RunConfig, run_scenario


def _user_urdf(tmp_path, name, edit):
    path = tmp_path / name
    path.write_text(edit(NOMINAL_URDF.read_text()))
    return path


def _drop_inertial(text: str) -> str:
    start = text.index("<inertial>", text.index('<link name="link1">'))
    return text[:start] + text[text.index("</inertial>", start) + len("</inertial>"):]


@pytest.mark.parametrize(
    "edit, message",
    [
        (_drop_inertial, "link 'link1' is moved by a joint but has no <inertial>"),
        (lambda t: t.replace('<sphere radius="0.07"/>', '<mesh filename="package://arm/tip.stl"/>'),
         "link 'ee' visual mesh 'package://arm/tip.stl' not found"),
    ],
)
def test_user_urdf_mistakes_exit_2_naming_file_and_element(edit, message, tmp_path, capsys):
    """A user's URDF with a missing inertial or an unknown mesh is rejected by name."""
    path = _user_urdf(tmp_path, "mine.urdf", edit)
    code = main(["run", "fl-mismatch", "--urdf", str(path), "--out", str(tmp_path / "o"),
                 "--no-replay"])
    err = capsys.readouterr().err
    assert code == 2 and str(path) in err and message in err


def test_real_urdf_with_other_joints_is_rejected(tmp_path, capsys):
    """Nominal and real URDFs whose joints differ exit 2 naming the joints."""
    real = _user_urdf(tmp_path, "real.urdf", lambda t: t.replace('"joint2"', '"elbow"'))
    code = main(["run", "fl-mismatch", "--urdf", str(NOMINAL_URDF), "--real-urdf", str(real),
                 "--out", str(tmp_path / "o"), "--no-replay"])
    err = capsys.readouterr().err
    assert code == 2 and "real.urdf: joints differ" in err and "'joint2'" in err


def test_user_urdf_is_perturbed_and_written_out(tmp_path):
    """Without --real-urdf a seeded 10-20 % perturbation is written as real.urdf and used."""
    config = RunConfig(urdf=str(NOMINAL_URDF), duration=0.3, replay=False, seed=4)
    metrics = run_scenario("fl-mismatch", config, tmp_path)
    assert metrics["config"]["perturbation"]["kind"] == "random"
    real = RobotModel.from_urdf(tmp_path / "real.urdf")
    nominal = RobotModel.from_urdf(NOMINAL_URDF)
    ratio = real.total_mass() / nominal.total_mass()
    assert 0.8 <= ratio <= 1.2 and ratio != 1.0


@pytest.mark.parametrize("robot, nv", [("ur5", 6), ("panda", 7)])
def test_default_trajectories_stay_inside_joint_limits(robot, nv, tmp_path):
    """Reference and unseen trajectories of UR5 and Panda lie inside the training box and limits."""
    arms = load_arm_pair(robot, work_dir=tmp_path)
    lo, hi = training_box(arms.nominal)
    assert arms.nominal.nv == nv and np.all(lo >= arms.nominal.lower_limits)
    assert np.all(hi <= arms.nominal.upper_limits)
    for traj in (reference_trajectory(arms.nominal), unseen_trajectory(arms.nominal)):
        q, _, _ = traj.sample(np.linspace(0, traj.duration, 200))
        assert np.all((q >= lo - 1e-12) & (q <= hi + 1e-12))


def test_panda_box_is_centred_on_its_ready_pose(tmp_path):
    """The Panda's default motions centre on its SRDF reference pose (shifted inside the
    limits), not on the mid-limit pose where joints 1 and 3 share an axis."""
    arms = load_arm_pair("panda", work_dir=tmp_path)
    ready = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    np.testing.assert_allclose(arms.nominal.reference_configuration, ready, atol=1e-4)
    np.testing.assert_array_equal(arms.real.reference_configuration,
                                  arms.nominal.reference_configuration)
    lo, hi = training_box(arms.nominal)
    assert np.all(lo >= arms.nominal.lower_limits) and np.all(hi <= arms.nominal.upper_limits)
    span = arms.nominal.upper_limits - arms.nominal.lower_limits
    np.testing.assert_allclose(hi - lo, 2 * np.minimum(0.25 * span, 1.0))
    centre = 0.5 * (lo + hi)
    np.testing.assert_allclose(centre[[0, 1, 2, 4, 5, 6]], ready[[0, 1, 2, 4, 5, 6]], atol=1e-4)
    assert centre[3] > ready[3]  # q4 = -3π/4 is within 1 rad of its lower limit: shifted up


def test_user_urdf_box_is_centred_in_the_limits(tmp_path):
    """Without a reference pose (a user's URDF) the box is the middle of the limits."""
    arm = RobotModel.from_urdf(_user_urdf(tmp_path, "arm.urdf", lambda t: t))
    assert arm.reference_configuration is None
    lo, hi = training_box(arm)
    np.testing.assert_allclose(0.5 * (lo + hi), 0.5 * (arm.lower_limits + arm.upper_limits))


def test_reference_configuration_of_wrong_size_is_rejected():
    """A reference pose must have one entry per joint; the error names the file."""
    with pytest.raises(ValueError, match="planar_2r_nominal.urdf: reference_q has 3 entries"):
        RobotModel.from_urdf(NOMINAL_URDF, reference_q=[0.0, 0.0, 0.0])


def test_box_and_reference_motion_come_from_the_source_not_the_name(tmp_path):
    """The 2R's Table 3 box and motion are data on its ArmSource; a plain URDF load has none."""
    table3 = RobotModel.from_source(NOMINAL_SOURCE, name="my arm")
    lo, hi = training_box(table3)
    np.testing.assert_allclose(lo, [-0.5, -2.0])
    np.testing.assert_allclose(hi, [4 * np.pi + 0.5, 2.0])
    q, _, _ = reference_trajectory(table3).sample(np.array([0.0, 5.0]))
    np.testing.assert_allclose(q, [[0.0, -np.pi / 2], [4 * np.pi, np.pi / 2]])
    plain = RobotModel.from_urdf(NOMINAL_URDF, name="planar-2r")  # the name alone decides nothing
    assert plain.source.training_box is None
    np.testing.assert_allclose(0.5 * sum(training_box(plain)),
                               0.5 * (plain.lower_limits + plain.upper_limits))


@pytest.mark.parametrize("field, value", [
    ("training_box", ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))),
    ("reference_motion", ((0.0,), (1.0,))),
])
def test_source_vectors_of_wrong_size_are_rejected(field, value):
    bad = dataclasses.replace(NOMINAL_SOURCE, **{field: value})
    with pytest.raises(ValueError, match=f"planar_2r_nominal.urdf: {field} has"):
        RobotModel.from_source(bad)


def test_source_box_must_be_ordered():
    bad = dataclasses.replace(NOMINAL_SOURCE, training_box=((1.0, 0.0), (0.0, 1.0)))
    with pytest.raises(ValueError, match="training_box needs lower < upper"):
        RobotModel.from_source(bad)


def test_learning_defaults_depend_on_the_arm(tmp_path):
    """2R: 12 trajectories at the Table 3 sweep speed; larger arms: 8 per joint, twice as fast;
    one EM start on both (two on the larger arms before 2026-12-18); three held-out motions on
    the 2R, six on the larger arms (three before 2026-12-18); an option overrides each."""
    from gp_ctc.learning.options import LearningOptions

    two = LearningOptions().resolved(load_arm_pair())
    ur5 = LearningOptions().resolved(load_arm_pair("ur5", work_dir=tmp_path))
    assert (two.n_trajectories, two.crossing_time, two.em_starts, two.n_test_trajectories) == (12, 5.0, 1, 3)
    assert (ur5.n_trajectories, ur5.crossing_time, ur5.em_starts, ur5.n_test_trajectories) == (48, 2.5, 1, 6)
    ur5_pair = load_arm_pair("ur5", work_dir=tmp_path)
    asked = LearningOptions(em_starts=2, n_test_trajectories=2).resolved(ur5_pair)
    assert (asked.em_starts, asked.n_test_trajectories) == (2, 2)
    with pytest.raises(ValueError, match="crossing_time"):
        LearningOptions(crossing_time=0.0).resolved(load_arm_pair())
    with pytest.raises(ValueError, match="em_starts must be >= 1"):
        LearningOptions(em_starts=0).resolved(load_arm_pair())
    with pytest.raises(ValueError, match="n_test_trajectories must be >= 1"):
        LearningOptions(n_test_trajectories=0).resolved(load_arm_pair())


def test_gp_scenario_on_ur5_uses_nv_gps(tmp_path):
    """gp-offline-unknown on UR5 fits 6 GPs and reports per-joint figures for 6 joints."""
    config = RunConfig(robot="ur5", duration=0.3, active_points=10, replay=False,
                       options={"n_trajectories": 2, "n_test_trajectories": 1, "sample_dt": 0.1})
    metrics = run_scenario("gp-offline-unknown", config, tmp_path)
    assert len(metrics["gp"]["n_active"]) == 6 and len(metrics["improvement"]) == 6
    assert json.loads((tmp_path / "metrics.json").read_text())["config"]["nv"] == 6


def test_any_arm_script_walks_through_the_library(tmp_path):
    """scripts/any_arm.py loads, perturbs, fits, controls and writes a replay for UR5."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "scripts" / "any_arm.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--robot", "ur5", "--trajectories", "2",
         "--active-points", "10", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "with GP: RMS error" in proc.stdout
    assert (tmp_path / "real.urdf").is_file() and (tmp_path / "replay.html").stat().st_size > 1e6


def test_arm_source_round_trips_through_json(tmp_path):
    """Rollouts store the arm's source as JSON; reading it back gives the same source."""
    arms = load_arm_pair("panda", work_dir=tmp_path)
    for source in (arms.real.source, NOMINAL_SOURCE):
        text = json.dumps(source.to_dict())
        assert ArmSource.from_dict(json.loads(text)) == source
    with pytest.raises(ValueError, match="meta: an arm source needs a 'urdf' entry"):
        ArmSource.from_dict({"package_dirs": []}, where="meta")
    with pytest.raises(ValueError, match=r"unknown arm source fields \['colour'\]"):
        ArmSource.from_dict({"urdf": "a.urdf", "colour": 1})


def test_user_source_sets_box_and_reference_motion(tmp_path):
    """A user's ArmSource gives the nominal and the perturbed real arm its box and motion."""
    path = _user_urdf(tmp_path, "arm.urdf", lambda t: t)
    source = ArmSource(str(path), training_box=(np.array([-1.0, -0.5]), np.array([1.0, 0.5])),
                       reference_motion=([-0.5, 0.0], [0.5, 0.25]))  # any vectors will do
    arms = load_arm_pair(urdf=source, work_dir=tmp_path)
    for arm in (arms.nominal, arms.real):
        np.testing.assert_allclose(np.array(training_box(arm)), [[-1.0, -0.5], [1.0, 0.5]])
    q, _, _ = reference_trajectory(arms.nominal).sample(np.array([5.0]))
    np.testing.assert_allclose(q[0], [0.5, 0.25])
    assert ArmSource.from_dict(json.loads(json.dumps(source.to_dict()))) == arms.nominal.source
    with pytest.raises(ValueError, match="package_dirs inside the ArmSource"):
        load_arm_pair(urdf=source, package_dirs=(tmp_path,), work_dir=tmp_path)
    with pytest.raises(ValueError, match="arm.urdf: training_box is not a vector of numbers"):
        RobotModel.from_source(dataclasses.replace(source, training_box=(["a", "b"], [1, 2])))


def test_source_outside_the_joint_limits_is_rejected(tmp_path):
    """A box beyond a joint's URDF limits is an error naming the file, field and joint."""
    bad = ArmSource(_user_urdf(tmp_path, "arm.urdf", lambda t: t),
                    training_box=((-1.0, -20.0), (1.0, 0.5)))
    with pytest.raises(ValueError, match=r"arm.urdf: training_box puts joint 'joint2' at -20 rad"):
        RobotModel.from_source(bad)
