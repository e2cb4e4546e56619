"""Plant effects: the TOML and URDF loaders, their errors, each arm's full set, the friction model."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.arms.pairs import load_nominal_arm
from gp_ctc.errors import InputError
from gp_ctc.sim.effects import (
    DEFAULT_SMOOTHING,
    FULL_EFFECTS_ARMS,
    Payload,
    PlantEffects,
    full_effects,
    load_effects,
)

GOOD = """
name = "test arm"
joints = ["joint2", "joint1"]
[friction]
viscous = [0.2, 0.1]
coulomb = 0.5
stribeck = [0.3, 0.0]
stribeck_velocity = 0.05
smoothing = 0.01
[rotor]
armature = [0.02, 0.01]
[payload]
frame = "ee"
mass = 0.3
com = [0.0, 0.0, 0.01]
inertia = { ixx = 1e-4, iyy = 2e-4, izz = 3e-4, ixy = 1e-5 }
[actuators]
saturation = true
lag = 0.003
"""


def _write(tmp_path, text, name="effects.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_toml_round_trip_and_resolve_reorders_by_joint_name(tmp_path, nominal_2r):
    """Every key is read; resolve() puts the vectors in the arm's joint order and broadcasts scalars."""
    e = PlantEffects.from_toml(_write(tmp_path, GOOD))
    assert e.name == "test arm" and e.saturation and e.lag == 0.003
    assert e.payload == Payload("ee", 0.3, (0.0, 0.0, 0.01), (1e-4, 1e-5, 0.0, 2e-4, 0.0, 3e-4))
    r = e.resolve(nominal_2r)
    assert r.joints == ("joint1", "joint2")
    assert r.viscous == (0.1, 0.2) and r.coulomb == (0.5, 0.5) and r.stribeck == (0.0, 0.3)
    assert r.armature == (0.01, 0.02) and r.smoothing == (0.01, 0.01)
    assert not r.is_rigid and r.has_friction
    assert r.to_dict()["viscous"] == [0.1, 0.2]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[friction]\nviscus = 1.0\n", r"unknown keys \['friction.viscus'\]"),
        ("colour = 1\n", r"unknown keys \['colour'\]"),
        ("[friction]\ncoulomb = [0.1, -0.2]\n", r"coulomb \(entry 1\) must be >= 0, got -0.2"),
        ('joints = ["joint1", "joint2"]\n[friction]\ncoulomb = [0.1, -0.2]\n',
         r"coulomb \(joint 'joint2'\) must be >= 0"),
        ("[friction]\nsmoothing = 0.0\n", r"smoothing \(entry 0\) must be > 0"),
        ("[rotor]\narmature = [0.1, 0.2, 0.3]\n", r"armature has 3 entries, .* has 2 joints"),
        ("[friction]\ncoulomb = \"lots\"\n", "friction.coulomb must be a number or a list"),
        ("[actuators]\nlag = -0.1\n", "lag must be a time constant >= 0"),
        ("[actuators]\nsaturation = 1\n", "actuators.saturation must be true or false"),
        ("[payload]\nframe = \"ee\"\nmass = -1.0\n", "payload.mass must be >= 0"),
        ("[payload]\nframe = \"ee\"\nmass = 1.0\ninertia = { ixx = -1.0 }\n", "not positive semi-definite"),
        ("[payload]\nframe = \"ee\"\nmass = 1.0\ninertia = { iyx = 1.0 }\n", r"unknown \['iyx'\]"),
        ("[payload]\nframe = \"nowhere\"\nmass = 1.0\n", "payload.frame 'nowhere' is not a frame"),
        ('joints = ["joint1", "elbow"]\n', r"joints \['joint1', 'elbow'\] are not the joints"),
        ("[friction\n", "not valid TOML"),
    ],
)
def test_toml_errors_name_the_file_and_the_key(tmp_path, nominal_2r, text, message):
    """Unknown keys, negative values, wrong lengths and bad types: an InputError naming file and key."""
    path = _write(tmp_path, text)
    with pytest.raises(InputError, match=message) as info:
        PlantEffects.from_toml(path).resolve(nominal_2r)
    assert str(path) in str(info.value)


def test_missing_file_is_an_input_error(tmp_path):
    """A file that is not there: InputError naming it."""
    with pytest.raises(InputError, match="cannot read the plant effects file"):
        PlantEffects.from_toml(tmp_path / "none.toml")


def test_from_urdf_reads_dynamics_damping_and_friction(tmp_path, panda):
    """<dynamics damping= friction=> become viscous and Coulomb friction; absent ones are zero."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text("""<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
        <dynamics damping="0.7" friction="0.25"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/></joint></robot>""")
    e = PlantEffects.from_urdf(urdf)
    assert e.joints == ("j1", "j2") and e.viscous == (0.7, 0.0) and e.coulomb == (0.25, 0.0)
    with pytest.raises(InputError, match=r"no moving joints \['j3'\]"):
        PlantEffects.from_urdf(urdf, joints=["j3"])
    # example-robot-data's Panda declares damping 0.003 on its arm joints (fingers left out)
    e = PlantEffects.from_urdf(panda.source.urdf, panda.joint_names).resolve(panda)
    assert e.viscous == (0.003,) * 7


def test_rigid_has_nothing_and_defaults_fill_in(nominal_2r):
    """rigid() is rigid; resolving it gives zero vectors and the default ε."""
    r = PlantEffects.rigid().resolve(nominal_2r)
    assert r.is_rigid and not r.has_friction
    assert r.coulomb == (0.0, 0.0) and r.smoothing == (DEFAULT_SMOOTHING,) * 2
    assert load_effects(None).is_rigid and load_effects("rigid").name == "rigid"
    with pytest.raises(InputError, match="rigid, full, typical or a FILE.toml"):
        load_effects("heavy")


@pytest.mark.parametrize("arm", FULL_EFFECTS_ARMS)
def test_full_effects_of_each_arm_have_every_effect(arm):
    """Each documented arm's full set: friction, armature, a payload at a tool frame, saturation, lag."""
    robot = load_nominal_arm(arm)
    e = full_effects(arm).resolve(robot)
    assert e.name == f"full:{arm}" and load_effects("full", arm) == full_effects(arm)
    assert min(e.coulomb) > 0 and min(e.armature) > 0
    assert e.payload is not None and e.payload.mass > 0 and e.saturation and 0 < e.lag <= 0.005
    # friction "a few %" of the arm's torques: below 5 % of each joint's effort limit
    assert np.all(np.add(e.coulomb, e.stribeck) < 0.05 * robot.model.effortLimit)


def test_full_effects_of_an_unknown_arm():
    """Only the documented arms have a full set; the message says what to do instead."""
    with pytest.raises(InputError, match="use --effects typical or give a FILE.toml"):
        full_effects("iiwa")


def test_panda_friction_is_gaz_et_al_sigmoid():
    """tanh form of Gaz et al.'s sigmoid (φ3 = 0): φ1 σ(φ2 q̇) − φ1/2 = (φ1/2) tanh(φ2 q̇ / 2)."""
    phi1 = np.array([0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489])
    phi2 = np.array([5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336])
    e = full_effects("panda").resolve(load_nominal_arm("panda"))
    for v in (-1.0, -0.05, 0.0, 0.02, 0.3, 2.0):
        dq = np.full(7, v)
        want = phi1 / (1.0 + np.exp(-phi2 * dq)) - phi1 / 2.0
        assert np.allclose(e.friction_torque(dq), want, rtol=1e-5, atol=1e-9)


def test_friction_model_and_its_slope(nominal_2r):
    """τ_f = b q̇ + (F_c + F_s e^{−(q̇/v_s)²}) tanh(q̇/ε): odd, F_c + F_s near 0⁺, b q̇ + F_c fast."""
    e = PlantEffects(viscous=(0.2, 0.0), coulomb=(1.0, 0.5), stribeck=(0.5, 0.0), stribeck_velocity=0.05,
                     smoothing=0.001).resolve(nominal_2r)
    f = e.friction_torque
    assert np.allclose(f(np.array([1e-2, 1e-2])), [0.2e-2 + 1.0 + 0.5 * np.exp(-0.04), 0.5], rtol=1e-6)
    assert np.allclose(f(np.array([3.0, 3.0])), [0.6 + 1.0, 0.5])
    assert np.allclose(f(np.array([-0.7, 0.4])), -f(np.array([0.7, -0.4])))
    assert np.allclose(e.friction_slope(), [0.2 + 1.5 / 0.001, 0.5 / 0.001])
    h = 1e-9
    assert np.allclose((f(np.full(2, h)) - f(np.full(2, -h))) / (2 * h), e.friction_slope(), rtol=1e-6)
