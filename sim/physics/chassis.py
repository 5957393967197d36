"""The robot's chassis: wheel radius and track width, read from the shipped URDF.

The own differential-drive robot ``assets/diff_drive.urdf`` (two driven wheels, two
frictionless casters) is the single source of truth for the kinematics of both motion backends
and of the odometry model: ``v = r (w_l + w_r) / 2``, ``omega = r (w_r - w_l) / b``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["BODY_RADIUS", "TRACK_WIDTH", "URDF_PATH", "WHEEL_RADIUS"]

#: The robot description shipped with the package.
URDF_PATH = Path(__file__).with_name("assets") / "diff_drive.urdf"


def _read_geometry(path: Path) -> tuple[float, float]:
    """(wheel radius, track width) from the URDF's wheel collision spheres and joints."""
    root = ET.parse(path).getroot()
    links = {link.get("name"): link for link in root.iter("link")}
    joints = {joint.get("name"): joint for joint in root.iter("joint")}
    sphere = links["left_wheel"].find("collision/geometry/sphere")
    if sphere is None:  # pragma: no cover - broken asset
        raise ValueError(f"{path}: left_wheel has no collision sphere")
    radius = float(sphere.get("radius", "nan"))
    y = []
    for name in ("left_wheel_joint", "right_wheel_joint"):
        origin = joints[name].find("origin")
        if origin is None:  # pragma: no cover - broken asset
            raise ValueError(f"{path}: {name} has no origin")
        y.append(float(origin.get("xyz", "0 0 0").split()[1]))
    return radius, abs(y[0] - y[1])


#: Wheel radius (m), read from the URDF.
#: Track width (m): distance between the wheel contact points, read from the URDF.
WHEEL_RADIUS, TRACK_WIDTH = _read_geometry(URDF_PATH)


def _read_body_radius(path: Path) -> float:
    """The radius of the disc about the axle's midpoint that holds every collision shape of
    the robot in the plane: the corners of the chassis' boxes, the wheel and caster spheres
    (each at its joint or origin offset)."""
    root = ET.parse(path).getroot()
    joints = {j.find("child").get("link"): j for j in root.iter("joint")}
    radius = 0.0
    for link in root.iter("link"):
        ox, oy = 0.0, 0.0
        joint = joints.get(link.get("name"))
        if joint is not None and joint.find("origin") is not None:
            ox, oy = (float(c) for c in joint.find("origin").get("xyz", "0 0 0").split()[:2])
        for col in link.iter("collision"):
            origin = col.find("origin")
            cx, cy = (float(c) for c in (origin.get("xyz", "0 0 0") if origin is not None
                                          else "0 0 0").split()[:2])
            geom = col.find("geometry")
            box, sphere = geom.find("box"), geom.find("sphere")
            if box is not None:
                hx, hy = (0.5 * float(c) for c in box.get("size").split()[:2])
                reach = ((abs(ox + cx) + hx) ** 2 + (abs(oy + cy) + hy) ** 2) ** 0.5
            elif sphere is not None:
                reach = ((ox + cx) ** 2 + (oy + cy) ** 2) ** 0.5 + float(sphere.get("radius"))
            else:  # pragma: no cover - the shipped robot has boxes and spheres only
                raise ValueError(f"{path}: unsupported collision geometry in {link.get('name')}")
            radius = max(radius, reach)
    return radius


#: Radius (m) of the robot's footprint: the smallest disc about the axle's midpoint that
#: holds all its collision shapes (0.2163 m: the chassis box's corners), read from the URDF.
BODY_RADIUS = _read_body_radius(URDF_PATH)
