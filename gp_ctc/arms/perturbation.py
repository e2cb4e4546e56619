"""Perturbed copies of a URDF: the "real" arm's links with changed mass, COM, inertia, length."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yourdfpy

from ..errors import InputError
from ..files import atomic_output
from .urdf_tools import URDFError, load_urdf

__all__ = ["LinkPerturbation", "perturb_urdf", "random_perturbation"]


@dataclass(frozen=True)
class LinkPerturbation:
    """Multiplicative changes to one link (1.0 leaves a property as it is).

    Attributes:
        mass: Scale of the mass; the rotational inertia scales with it (same shape, denser).
        length: Scale of the link along its axis (the direction from its joint to its child
            joint): the child joints' origins, the COM offset and the visual/collision geometry
            stretch by it, and the inertia follows as for a body stretched along that axis
            (a uniform rod of length a keeps I = m a^2 / 12).
        com: Extra scale of the COM offset from the link frame, inertia about the COM unchanged.
        inertia: Extra scale of the rotational inertia about the COM.
    """

    mass: float = 1.0
    length: float = 1.0
    com: float = 1.0
    inertia: float = 1.0

    def __post_init__(self) -> None:
        for name in ("mass", "length", "com", "inertia"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"LinkPerturbation.{name} must be a positive number, got {value}")


def _stretch(axis: np.ndarray, factor: float) -> np.ndarray:
    """Linear map stretching space by ``factor`` along the unit vector ``axis``, shape (3, 3)."""
    return np.eye(3) + (factor - 1.0) * np.outer(axis, axis)


def _perturb_link(urdf: yourdfpy.URDF, link_name: str, change: LinkPerturbation) -> None:
    """Apply one LinkPerturbation in place."""
    link = urdf.link_map[link_name]
    children = [j for j in urdf.robot.joints if j.parent == link_name]
    offsets = [j.origin[:3, 3] for j in children if np.linalg.norm(j.origin[:3, 3]) > 0]
    if change.length != 1.0 and not offsets:
        raise URDFError(f"link '{link_name}' has no child joint, so its length is undefined")
    axis = offsets[0] / np.linalg.norm(offsets[0]) if offsets else np.array([1.0, 0.0, 0.0])
    stretch = _stretch(axis, change.length)
    for joint in children:
        joint.origin[:3, 3] = stretch @ joint.origin[:3, 3]
    inertial = link.inertial
    if inertial is not None:
        rot = inertial.origin[:3, :3]
        inertial.origin[:3, 3] = change.com * (stretch @ inertial.origin[:3, 3])
        # Second moment about the COM in the link frame, stretched, back to an inertia tensor.
        inertia_link = rot @ np.asarray(inertial.inertia, float) @ rot.T
        second = 0.5 * np.trace(inertia_link) * np.eye(3) - inertia_link
        second = stretch @ second @ stretch.T
        inertia_link = np.trace(second) * np.eye(3) - second
        inertial.inertia = change.mass * change.inertia * (rot.T @ inertia_link @ rot)
        inertial.mass = change.mass * inertial.mass
    for item in [*link.visuals, *link.collisions]:
        _stretch_geometry(item, axis, change.length, link_name)


def _stretch_geometry(item, axis: np.ndarray, factor: float, link_name: str) -> None:
    """Stretch one visual or collision element along ``axis``."""
    if factor == 1.0 or item.geometry is None:
        return
    origin = item.origin if item.origin is not None else np.eye(4)
    origin[:3, 3] = _stretch(axis, factor) @ origin[:3, 3]
    item.origin = origin
    geom = item.geometry
    local_axis = np.abs(origin[:3, :3].T @ axis)
    if geom.cylinder is not None and local_axis[2] > 0.99:
        geom.cylinder.length *= factor
    elif geom.box is not None:
        geom.box.size = _stretch(local_axis, factor) @ np.asarray(geom.box.size, float)
    elif geom.mesh is not None:
        scale = np.ones(3) if geom.mesh.scale is None else np.broadcast_to(geom.mesh.scale, 3)
        geom.mesh.scale = np.diag(_stretch(local_axis, factor)) * scale
    elif geom.sphere is None and geom.cylinder is not None:
        raise URDFError(f"link '{link_name}': cannot stretch a cylinder across its axis")


def perturb_urdf(
    src: str | os.PathLike,
    dst: str | os.PathLike,
    changes: Mapping[str, LinkPerturbation],
) -> Path:
    """Write a copy of a URDF with some links' parameters changed.

    Args:
        src: Nominal URDF.
        dst: Output file, written atomically (temporary file, then rename).
        changes: Link name → LinkPerturbation.

    Returns:
        The output path.

    Raises:
        URDFError: for an unknown link name or an impossible change.
    """
    src, dst = Path(src), Path(dst)
    urdf = load_urdf(src)
    for link_name, change in changes.items():
        if link_name not in urdf.link_map:
            raise URDFError(f"{src}: no link named '{link_name}' (links: {sorted(urdf.link_map)})")
        try:
            _perturb_link(urdf, link_name, change)
        except URDFError as exc:
            raise URDFError(f"{src}: {exc}") from exc
    with atomic_output(dst) as tmp:
        urdf.write_xml_file(str(tmp))
    return dst


def random_perturbation(
    src: str | os.PathLike,
    rng: np.random.Generator,
    low: float = 0.10,
    high: float = 0.20,
) -> dict[str, LinkPerturbation]:
    """Seeded random changes of mass, COM and inertia of every moving link.

    Each factor is 1 ± u with u ~ U(low, high) and a random sign, so every parameter changes
    by 10–20 % by default. Lengths (kinematics) are left alone.
    """
    urdf = load_urdf(src)
    moving = [j.child for j in urdf.robot.joints if j.type != "fixed"]

    def factor() -> float:
        return float(1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(low, high))

    return {
        name: LinkPerturbation(mass=factor(), com=factor(), inertia=factor())
        for name in moving
        if urdf.link_map[name].inertial is not None
    }
