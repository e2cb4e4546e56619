"""`--effects typical`: one rule gives any arm friction, armature, a payload and lag."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from gp_ctc.arms.pairs import load_nominal_arm
from gp_ctc.arms.sources import EXAMPLE_ARMS
from gp_ctc.errors import InputError
from gp_ctc.run_config import RunConfig
from gp_ctc.scenarios import run_scenario
from gp_ctc.sim.effects import full_effects, load_effects
from gp_ctc.sim.typical_effects import (
    COULOMB_EXPONENT,
    COULOMB_SCALE,
    DRY_DECELERATION_CAP,
    STRIBECK_SHARE,
    typical_effects,
)


def test_the_power_law_passes_through_the_pandas_identified_levels():
    """Gaz et al.'s Panda: mean Coulomb 0.42 N m on the 87 N m joints, 0.29 N m on the 12 N m ones."""
    panda = full_effects("panda").coulomb
    for limit, levels in ((87.0, panda[:4]), (12.0, panda[4:])):
        assert COULOMB_SCALE * limit ** COULOMB_EXPONENT == pytest.approx(np.mean(levels), rel=0.05)


@pytest.mark.parametrize("arm", EXAMPLE_ARMS)
def test_every_example_arm_gets_every_effect_within_the_cap(arm):
    robot = load_nominal_arm(arm)
    e = typical_effects(robot).resolve(robot)
    assert e.name == f"typical:{arm}" and load_effects("typical", arm, robot) == typical_effects(robot)
    assert min(e.coulomb) > 0 and min(e.armature) > 0 and not e.saturation and e.lag == 0.002
    assert e.payload.frame in [f.name for f in robot.model.frames] and e.payload.mass > 0
    dry = np.add(e.coulomb, e.stribeck)
    accel = dry * np.diag(np.linalg.inv(robot.mass_matrix(robot.reference_configuration)))
    assert np.all(accel <= DRY_DECELERATION_CAP * (1 + 1e-12))
    limits = np.asarray(robot.model.effortLimit)
    law = COULOMB_SCALE * np.where(limits > 0, limits, limits[limits > 0].min()) ** COULOMB_EXPONENT
    capped = np.isclose(accel, DRY_DECELERATION_CAP)
    assert np.allclose(np.asarray(e.coulomb)[~capped], law[~capped])  # the law where the cap is slack
    assert np.all(np.asarray(e.coulomb) <= law * (1 + 1e-12))
    assert np.allclose(e.stribeck, STRIBECK_SHARE * np.asarray(e.coulomb))


def test_ur5_typical_is_of_the_size_of_its_chosen_full_set(ur5):
    typical, full = typical_effects(ur5).resolve(ur5), full_effects("ur5").resolve(ur5)
    ratio = np.asarray(typical.coulomb) / np.asarray(full.coulomb)
    assert np.all((ratio > 0.4) & (ratio < 1.0))  # 0.48 / 0.34 N m against 0.72 / 0.66
    assert np.allclose(typical.armature, full.armature, rtol=0.05)  # the same 3 % rule
    assert typical.payload.frame == "tool0" or typical.payload.frame == "wrist_3_link"


def test_a_joint_without_an_effort_limit_takes_the_smallest_given_one():
    """The Bravo 7's continuous joints have effort 0 in its URDF."""
    robot = load_nominal_arm("bravo7")
    limits = np.asarray(robot.model.effortLimit)
    assert (limits == 0).any()
    e = typical_effects(robot)
    smallest = COULOMB_SCALE * limits[limits > 0].min() ** COULOMB_EXPONENT
    assert np.all(np.asarray(e.coulomb)[limits == 0] <= smallest * (1 + 1e-12))


def test_an_arm_without_any_effort_limit_is_refused(nominal_2r):
    robot = copy.copy(nominal_2r)
    robot.model = nominal_2r.model.copy()
    robot.model.effortLimit = np.zeros(robot.nv)
    with pytest.raises(InputError, match="no joint an effort limit.*FILE.toml"):
        typical_effects(robot)
    with pytest.raises(InputError, match="pass the robot"):
        load_effects("typical", "planar-2r")


def test_a_run_with_typical_effects_records_them(tmp_path):
    """`gp-ctc run fl-mismatch --effects typical`: the plant has them, metrics.json says so."""
    config = RunConfig(robot="planar-2r", duration=0.5, effects="typical", replay=False)
    metrics = run_scenario("fl-mismatch", config, tmp_path / "run")
    assert metrics["config"]["effects"].startswith("typical:planar-2r")
    rigid = run_scenario("fl-mismatch", RunConfig(robot="planar-2r", duration=0.5, replay=False),
                         tmp_path / "r")
    assert metrics["tracking"]["rms_error"] != rigid["tracking"]["rms_error"]
