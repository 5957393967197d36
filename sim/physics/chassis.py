"""The robot's chassis: wheel radius and track width, read from the shipped URDF.

The own differential-drive robot ``assets/diff_drive.urdf`` (two driven wheels, two
frictionless casters) is the single source of truth for the kinematics of both motion backends
and of the odometry model: ``v = r (w_l + w_r) / 2``, ``omega = r (w_r - w_l) / b``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["TRACK_WIDTH", "URDF_PATH", "WHEEL_RADIUS"]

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
