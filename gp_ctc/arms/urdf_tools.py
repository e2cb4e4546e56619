"""Read and validate URDF files (lxml, yourdfpy); continuous joints as revolute ones for Pinocchio."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from ..errors import InputError

__all__ = [
    "CONTINUOUS_RANGE",
    "URDFError",
    "check_same_structure",
    "continuous_as_revolute",
    "load_urdf",
    "validate_urdf",
]


class URDFError(InputError):
    """A URDF file is malformed or unsuitable; the message names the file and the element."""


def load_urdf(path: str | os.PathLike) -> yourdfpy.URDF:
    """Parse a URDF without loading meshes; errors name the file (and the link or joint of a
    number that is not finite, or of a limit with lower > upper)."""
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"{path}: no such URDF file")
    try:
        tree = etree.parse(str(path))  # strict: yourdfpy would silently recover from broken XML
    except etree.XMLSyntaxError as exc:
        raise URDFError(f"{path}: malformed URDF: {exc}") from exc
    _check_numbers(path, tree.getroot())
    try:
        return yourdfpy.URDF.load(
            str(path), build_scene_graph=False, build_collision_scene_graph=False,
            load_meshes=False, load_collision_meshes=False,
        )
    except Exception as exc:  # lxml and yourdfpy raise many types
        raise URDFError(f"{path}: malformed URDF: {exc}") from exc


CONTINUOUS_RANGE = 2 * np.pi
"""Position limits [rad] (±) given to a continuous joint, loaded as a revolute one."""


def continuous_as_revolute(path: str | os.PathLike) -> str | None:
    """The URDF's text with every ``continuous`` joint made ``revolute`` with limits
    ±:data:`CONTINUOUS_RANGE` (its effort and velocity limits kept; 0, i.e. none, where it has
    none), or None if it has no continuous joint.

    Pinocchio gives a continuous joint two position coordinates (cos, sin) for one velocity;
    as a revolute joint its dynamics are the same with one angle, so every joint vector of
    gp_ctc keeps one entry per joint. The motions here stay within a radian or so of the
    reference pose, far inside the limits given.
    """
    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    root = etree.parse(str(path), parser).getroot()
    joints = [j for j in root.iter("joint") if j.get("type") == "continuous"]
    if not joints:
        return None
    for joint in joints:
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = etree.SubElement(joint, "limit")
        limit.set("lower", repr(-CONTINUOUS_RANGE))
        limit.set("upper", repr(CONTINUOUS_RANGE))
        for unknown in ("effort", "velocity"):  # required of a revolute joint; 0: none given
            limit.set(unknown, limit.get(unknown, "0"))
    return etree.tostring(root, encoding="unicode")


def _resolve_mesh(filename: str, urdf_path: Path, package_dirs: Sequence[Path]) -> Path | None:
    """Find a mesh file on disk, or None."""
    if filename.startswith("package://"):
        rel = filename[len("package://"):]
        candidates = [Path(d) / rel for d in package_dirs]
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    else:
        candidates = [urdf_path.parent / filename]
    return next((c for c in candidates if c.is_file()), None)


def validate_urdf(
    path: str | os.PathLike, package_dirs: Sequence[str | os.PathLike] = ()
) -> yourdfpy.URDF:
    """Check a URDF for what dynamics needs; return the parsed robot.

    Checks: well-formed XML and URDF (yourdfpy's validation); every number a link, joint or
    material gives (origins, axes, limits, dynamics, masses, inertias, geometry, colours) is a
    finite number; no joint's ``<limit>`` has lower > upper; every link moved by a joint has an
    ``<inertial>`` with a positive mass and a physically valid inertia; every mesh file exists
    (``package://`` names under ``package_dirs``, relative names under the URDF's folder).
    Joint types are checked when the model is built (:class:`~gp_ctc.arms.robot.RobotModel`).

    Args:
        path: URDF file.
        package_dirs: Folders that contain the packages ``package://`` names refer to (the
            *parent* of each package folder).

    Raises:
        URDFError: naming the file and the element at fault.
    """
    path = Path(path)
    urdf = load_urdf(path)
    if not urdf.validate(validation_fn=lambda errors: not errors):
        raise URDFError(f"{path}: invalid URDF: {'; '.join(str(e) for e in urdf.errors)}")
    links = urdf.link_map
    for joint in urdf.robot.joints:
        for end in (joint.parent, joint.child):
            if end not in links:
                raise URDFError(f"{path}: joint '{joint.name}' names unknown link '{end}'")
        if joint.type == "fixed":
            continue
        _check_inertial(path, links[joint.child])
    dirs = [Path(d) for d in package_dirs]
    for link in urdf.robot.links:
        for kind, items in (("visual", link.visuals), ("collision", link.collisions)):
            for item in items:
                mesh = item.geometry.mesh if item.geometry is not None else None
                if mesh is not None and _resolve_mesh(mesh.filename, path, dirs) is None:
                    raise URDFError(
                        f"{path}: link '{link.name}' {kind} mesh '{mesh.filename}' not found"
                        + (f" (package dirs: {[str(d) for d in dirs]})" if dirs else "")
                    )
    return urdf


# Numeric attributes per URDF element (a value may hold several numbers, e.g. xyz="0 0 1").
_NUMBERS = {
    "origin": ("xyz", "rpy"),
    "axis": ("xyz",),
    "limit": ("lower", "upper", "effort", "velocity"),
    "dynamics": ("damping", "friction"),
    "safety_controller": ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"),
    "calibration": ("rising", "falling", "reference_position"),
    "mimic": ("multiplier", "offset"),
    "mass": ("value",),
    "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
    "box": ("size",),
    "cylinder": ("radius", "length"),
    "sphere": ("radius",),
    "mesh": ("scale",),
    "color": ("rgba",),
}


def _check_numbers(path: Path, root) -> None:
    """Raise URDFError naming the file, the link or joint and the element of the first number
    that is not finite (NaN, inf, 1e999) or not a number, and of a limit with lower > upper.

    Pinocchio's parser drops an element it cannot read (a NaN inertial origin makes the link
    massless) and yourdfpy reads NaN as a number, so the raw XML is read here.
    """
    for owner in root:
        if owner.tag not in ("link", "joint", "material"):
            continue
        who = f"{owner.tag} '{owner.get('name')}'"
        for element in owner.iter():
            for attr in _NUMBERS.get(element.tag, ()):
                text = element.get(attr)
                if text is None:
                    continue
                where = "".join(f"<{e.tag}>" for e in _ancestry(element, owner))[:-1]
                try:
                    values = [float(v) for v in text.split()]
                except ValueError:
                    values = None
                if values is None or not np.isfinite(values).all():
                    raise URDFError(f"{path}: {who}: {where} {attr}={text!r}>: not a finite "
                                    "number")
        limit = owner.find("limit") if owner.tag == "joint" else None
        if limit is not None and limit.get("lower") is not None and limit.get("upper") is not None:
            lower, upper = float(limit.get("lower")), float(limit.get("upper"))
            if lower > upper:
                raise URDFError(f"{path}: joint '{owner.get('name')}' <limit> has lower={lower:g} "
                                f"> upper={upper:g}")


def _ancestry(element, owner) -> list:
    """The elements from just below ``owner`` down to ``element``."""
    chain = []
    while element is not owner and element is not None:
        chain.append(element)
        element = element.getparent()
    return chain[::-1]


def _check_inertial(path: Path, link: yourdfpy.Link) -> None:
    """Raise URDFError unless the link has a positive mass and a valid inertia tensor."""
    inertial = link.inertial
    if inertial is None or inertial.mass is None:
        raise URDFError(f"{path}: link '{link.name}' is moved by a joint but has no <inertial>")
    if not (np.isfinite(inertial.mass) and inertial.mass > 0):
        raise URDFError(f"{path}: link '{link.name}' <mass value> must be > 0, got {inertial.mass}")
    inertia = np.asarray(inertial.inertia, dtype=float)
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T)) if np.isfinite(inertia).all() else None
    scale = max(1e-12, float(np.abs(inertia).max()))
    if eig is None or eig.min() < -1e-9 * scale or any(
        eig[i] + eig[j] < eig[k] - 1e-9 * scale for i, j, k in ((0, 1, 2), (0, 2, 1), (1, 2, 0))
    ):
        raise URDFError(f"{path}: link '{link.name}' <inertia> is not physically valid: {inertia}")


def check_same_structure(nominal: str | os.PathLike, real: str | os.PathLike) -> None:
    """Raise URDFError unless two URDFs have the same joints (names, types, parents, axes).

    The nominal and the real arm must differ only in parameters, never in structure.
    """
    a, b = load_urdf(nominal), load_urdf(real)
    ja, jb = a.joint_map, b.joint_map
    only_a, only_b = sorted(set(ja) - set(jb)), sorted(set(jb) - set(ja))
    if only_a or only_b:
        raise URDFError(
            f"{real}: joints differ from {nominal}: missing {only_a or 'none'}, "
            f"extra {only_b or 'none'}"
        )
    for name, joint in ja.items():
        other = jb[name]
        for field in ("type", "parent", "child"):
            if getattr(joint, field) != getattr(other, field):
                raise URDFError(
                    f"{real}: joint '{name}' {field} is '{getattr(other, field)}' but "
                    f"'{getattr(joint, field)}' in {nominal}"
                )
        axis_a = np.zeros(3) if joint.axis is None else np.asarray(joint.axis, float)
        axis_b = np.zeros(3) if other.axis is None else np.asarray(other.axis, float)
        if joint.type != "fixed" and not np.allclose(axis_a, axis_b):
            raise URDFError(f"{real}: joint '{name}' <axis> {axis_b} differs from {axis_a} in {nominal}")
