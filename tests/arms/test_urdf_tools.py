"""URDF validation and perturbation: the real 2R file is the tool's output; mistakes are named."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.arms.perturbation import LinkPerturbation, perturb_urdf, random_perturbation
from gp_ctc.arms.planar_2r import NOMINAL_URDF, REAL, REAL_URDF, write_real_urdf
from gp_ctc.arms.robot import RobotModel
from gp_ctc.arms.urdf_tools import URDFError, check_same_structure, load_urdf, validate_urdf


def _params(path):
    """Masses, COMs, inertias and joint origins of a URDF, in a comparable form."""
    urdf = load_urdf(path)
    links = {
        link.name: (link.inertial.mass, link.inertial.origin.round(12).tolist(),
                    np.asarray(link.inertial.inertia).round(12).tolist())
        for link in urdf.robot.links if link.inertial is not None
    }
    joints = {j.name: (j.type, j.origin.round(12).tolist()) for j in urdf.robot.joints}
    return links, joints


def test_real_urdf_is_the_tool_output_of_table_2(tmp_path):
    """planar_2r_real.urdf equals what the perturbation tool makes from the nominal file."""
    fresh = write_real_urdf(tmp_path / "real.urdf")
    assert _params(fresh) == _params(REAL_URDF)


def test_real_urdf_is_the_table_2_rod_arm():
    """The real file holds rods of Table 2: lengths 2.1/0.8 m, masses 1/1.16 kg, I = m a²/12."""
    links, joints = _params(REAL_URDF)
    assert np.isclose(joints["joint2"][1][0][3], REAL.a1)
    assert np.isclose(joints["ee_joint"][1][0][3], REAL.a2)
    for name, a, m in (("link1", REAL.a1, REAL.m1), ("link2", REAL.a2, REAL.m2)):
        mass, origin, inertia = links[name]
        assert np.isclose(mass, m) and np.isclose(origin[0][3], a / 2)
        assert np.allclose(np.diag(inertia), [0, m * a**2 / 12, m * a**2 / 12])


def test_both_2r_files_validate_and_share_structure():
    """The committed 2R URDFs pass validation and have identical joints."""
    validate_urdf(NOMINAL_URDF)
    validate_urdf(REAL_URDF)
    check_same_structure(NOMINAL_URDF, REAL_URDF)


def test_mass_com_inertia_scaling(tmp_path):
    """mass scales mass and inertia; com moves the COM only; inertia scales inertia only."""
    out = perturb_urdf(NOMINAL_URDF, tmp_path / "p.urdf",
                       {"link1": LinkPerturbation(mass=2.0, com=0.5, inertia=3.0)})
    (m0, o0, i0), (m1, o1, i1) = _params(NOMINAL_URDF)[0]["link1"], _params(out)[0]["link1"]
    assert np.isclose(m1, 2 * m0)
    assert np.isclose(o1[0][3], 0.5 * o0[0][3])
    assert np.allclose(i1, 6 * np.asarray(i0))


def test_random_perturbation_is_seeded_and_bounded(tmp_path):
    """random_perturbation gives the same changes for the same seed, each within 10-20 %."""
    a = random_perturbation(NOMINAL_URDF, np.random.default_rng(3))
    b = random_perturbation(NOMINAL_URDF, np.random.default_rng(3))
    assert a == b and set(a) == {"link1", "link2"}
    for change in a.values():
        for f in (change.mass, change.com, change.inertia):
            assert 0.10 - 1e-12 <= abs(f - 1) <= 0.20 + 1e-12
    RobotModel.from_urdf(perturb_urdf(NOMINAL_URDF, tmp_path / "r.urdf", a))


def _write(tmp_path, text, name="bad.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _nominal_text():
    return NOMINAL_URDF.read_text()


def test_malformed_xml_names_the_file(tmp_path):
    """Broken XML raises URDFError naming the file."""
    path = _write(tmp_path, "<robot name='x'><link name='a'></robot>")
    with pytest.raises(URDFError, match="bad.urdf: malformed URDF"):
        validate_urdf(path)


def test_missing_inertial_names_the_link(tmp_path):
    """A moving link without <inertial> is named in the error."""
    text = _nominal_text()
    start = text.index("<inertial>", text.index('<link name="link2">'))
    end = text.index("</inertial>", start) + len("</inertial>")
    path = _write(tmp_path, text[:start] + text[end:])
    with pytest.raises(URDFError, match="link 'link2' is moved by a joint but has no <inertial>"):
        validate_urdf(path)
    with pytest.raises(URDFError, match="bad.urdf"):
        RobotModel.from_urdf(path)


def test_unphysical_inertia_and_mass_are_named(tmp_path):
    """Negative mass or an inertia violating the triangle inequality name the link."""
    path = _write(tmp_path, _nominal_text().replace('<mass value="1"/>', '<mass value="-1"/>', 1))
    with pytest.raises(URDFError, match="link 'link1' <mass value> must be > 0"):
        validate_urdf(path)
    bad = _nominal_text().replace('ixx="0" ixy="0" ixz="0" iyy="0.3333333333333333"',
                                  'ixx="5" ixy="0" ixz="0" iyy="0.3333333333333333"', 1)
    with pytest.raises(URDFError, match="link 'link1' <inertia> is not physically valid"):
        validate_urdf(_write(tmp_path, bad))


def test_unknown_mesh_is_named(tmp_path):
    """A mesh file that cannot be found is named with its link."""
    text = _nominal_text().replace('<sphere radius="0.07"/>', '<mesh filename="package://nope/tip.stl"/>')
    with pytest.raises(URDFError, match="link 'ee' visual mesh 'package://nope/tip.stl' not found"):
        validate_urdf(_write(tmp_path, text))


def test_structure_mismatch_is_named(tmp_path):
    """Nominal and real arms with different joints are rejected, naming the joint."""
    renamed = _write(tmp_path, _nominal_text().replace('"joint2"', '"elbow"'))
    with pytest.raises(URDFError, match=r"joints differ .*missing \['joint2'\].*extra \['elbow'\]"):
        check_same_structure(NOMINAL_URDF, renamed)
    axis = _write(tmp_path, _nominal_text().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1 0"/>', 1),
                  "axis.urdf")
    with pytest.raises(URDFError, match="joint 'joint1' <axis>"):
        check_same_structure(NOMINAL_URDF, axis)


def test_perturbation_errors(tmp_path):
    """Unknown links and non-positive factors are rejected."""
    with pytest.raises(URDFError, match="no link named 'link9'"):
        perturb_urdf(NOMINAL_URDF, tmp_path / "x.urdf", {"link9": LinkPerturbation(mass=2)})
    with pytest.raises(ValueError, match="LinkPerturbation.mass must be a positive"):
        LinkPerturbation(mass=0)
    with pytest.raises(URDFError, match="no such URDF file"):
        load_urdf(tmp_path / "missing.urdf")
