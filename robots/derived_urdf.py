"""Derived URDFs: a packaged robot model adapted for the workbench without editing its files.

A robot from a model package (``example-robot-data``) lacks what the workbench needs: the
frames PlaCo requires (``trunk``, ``left_foot``, ``right_foot``), mesh paths that resolve
outside its package tree, and it has joints (arms, waist) that the walking IK does not
drive. :func:`derive_urdf` writes a copy of the URDF into a cache folder with

- every ``package://`` mesh path made absolute, so pinocchio (PlaCo) and PyBullet both
  find the meshes without ``ROS_PACKAGE_PATH`` and wherever the copy lives;
- the joints that the IK does not drive turned into ``fixed`` joints at a given posture
  (the joint rotation folded into the joint origin), so that every simulator and model
  holds them there rigidly and the model's joints are exactly the driven ones;
- extra frame links on fixed joints (e.g. the soles below the ankles);
- a tiny inertial on every link that has none (PyBullet gives such links 1 kg).

The file name carries a hash of the source file and of the edits, so a changed source or a
changed edit writes a new file; an existing file is reused. The folder is
``$BIPED_WORKBENCH_CACHE`` if set, else ``~/.cache/biped-workbench``.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from robots.description import RobotError

FRAME_MASS = 1e-5  # [kg] inertial given to frame-only links
FRAME_INERTIA = 1e-9  # [kg m^2]
GENERATOR_VERSION = "1"  # bump when the output of derive_urdf changes for the same input


@dataclass(frozen=True)
class FrameLink:
    """A massless frame link added on a fixed joint."""

    name: str
    parent: str  # existing link
    xyz: tuple[float, float, float]  # [m] in the parent link frame
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [rad]


def cache_dir() -> Path:
    """The folder of the derived files (``$BIPED_WORKBENCH_CACHE`` or ``~/.cache/biped-workbench``)."""
    env = os.environ.get("BIPED_WORKBENCH_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "biped-workbench"


# --------------------------------------------------------------------------- rotations
Matrix = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def rpy_matrix(roll: float, pitch: float, yaw: float) -> Matrix:
    """URDF rotation ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def axis_angle_matrix(axis: tuple[float, float, float], angle: float) -> Matrix:
    """Rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    n = math.sqrt(sum(a * a for a in axis))
    x, y, z = (a / n for a in axis)
    c, s = math.cos(angle), math.sin(angle)
    k = 1.0 - c
    return (
        (c + x * x * k, x * y * k - z * s, x * z * k + y * s),
        (y * x * k + z * s, c + y * y * k, y * z * k - x * s),
        (z * x * k - y * s, z * y * k + x * s, c + z * z * k),
    )


def matmul(a: Matrix, b: Matrix) -> Matrix:
    """Product of two 3x3 matrices."""
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3))  # type: ignore[return-value]


def matrix_rpy(R: Matrix) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw [rad] of a rotation matrix."""
    pitch = math.atan2(-R[2][0], math.hypot(R[0][0], R[1][0]))
    if math.cos(pitch) > 1e-9:
        return math.atan2(R[2][1], R[2][2]), pitch, math.atan2(R[1][0], R[0][0])
    return math.atan2(-R[1][2], R[1][1]), pitch, 0.0  # gimbal lock: yaw folded into roll


def _floats(text: str | None, default: tuple[float, float, float]) -> tuple[float, float, float]:
    if not text:
        return default
    values = tuple(float(v) for v in text.split())
    if len(values) != 3:
        raise RobotError(f"expected three numbers, got {text!r}")
    return values  # type: ignore[return-value]


def _vec(values: tuple[float, ...]) -> str:
    return " ".join(f"{v:.12g}" for v in values)


# --------------------------------------------------------------------------- edits
def _absolute_meshes(root: ET.Element, package_share: Path) -> None:
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith("package://"):
            path = package_share / filename[len("package://") :]
            if not path.is_file():
                raise RobotError(f"mesh {filename!r} not found at {path}")
            mesh.set("filename", str(path))


def _freeze(root: ET.Element, posture: Mapping[str, float], keep: set[str]) -> list[str]:
    """Turn the movable joints not in ``keep`` into fixed joints at ``posture`` (default 0)."""
    frozen = []
    movable = {"revolute", "continuous", "prismatic"}
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        if joint.get("type") not in movable or name in keep:
            continue
        angle = float(posture.get(name, 0.0))
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = _floats(origin.get("xyz"), (0.0, 0.0, 0.0))
        rpy = _floats(origin.get("rpy"), (0.0, 0.0, 0.0))
        axis_el = joint.find("axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, (1.0, 0.0, 0.0))
        if joint.get("type") == "prismatic":
            n = math.sqrt(sum(a * a for a in axis))
            R0 = rpy_matrix(*rpy)
            shift = tuple(sum(R0[i][k] * axis[k] / n for k in range(3)) * angle for i in range(3))
            xyz = tuple(x + d for x, d in zip(xyz, shift, strict=True))  # type: ignore[assignment]
        elif angle != 0.0:
            rpy = matrix_rpy(matmul(rpy_matrix(*rpy), axis_angle_matrix(axis, angle)))
        origin.set("xyz", _vec(xyz))
        origin.set("rpy", _vec(rpy))
        joint.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
            for child in joint.findall(tag):
                joint.remove(child)
        frozen.append(name)
    unknown = set(posture) - set(frozen)
    if unknown:
        raise RobotError(f"posture names joints that are not frozen: {sorted(unknown)}")
    return frozen


def _tiny_inertial(link: ET.Element) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{FRAME_MASS:g}")
    i = f"{FRAME_INERTIA:g}"
    ET.SubElement(inertial, "inertia", ixx=i, ixy="0", ixz="0", iyy=i, iyz="0", izz=i)


def _add_frames(root: ET.Element, frames: tuple[FrameLink, ...]) -> None:
    links = {link.get("name") for link in root.findall("link")}
    for frame in frames:
        if frame.name in links:
            raise RobotError(f"frame link {frame.name!r} already exists")
        if frame.parent not in links:
            raise RobotError(f"frame {frame.name!r}: no parent link {frame.parent!r}")
        ET.SubElement(root, "link", name=frame.name)  # its inertial comes with the others
        joint = ET.SubElement(root, "joint", name=f"{frame.name}_frame_joint", type="fixed")
        ET.SubElement(joint, "origin", xyz=_vec(frame.xyz), rpy=_vec(frame.rpy))
        ET.SubElement(joint, "parent", link=frame.parent)
        ET.SubElement(joint, "child", link=frame.name)
        links.add(frame.name)


def derived_urdf_text(
    source: Path,
    package_share: Path,
    keep_joints: tuple[str, ...],
    posture: Mapping[str, float],
    frames: tuple[FrameLink, ...],
) -> str:
    """The derived URDF of ``source`` (see the module docstring).

    Args:
        source: the package's URDF.
        package_share: the folder that ``package://`` paths are relative to.
        keep_joints: the movable joints that stay movable (the IK's joints).
        posture: angles [rad] (or offsets [m]) of the frozen joints; others frozen at 0.
        frames: frame links to add.

    Raises:
        RobotError: a kept joint, a frame parent or a mesh is missing.
    """
    try:
        root = ET.parse(source).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"cannot read URDF {source}: {exc}") from None
    names = {joint.get("name") for joint in root.findall("joint")}
    missing = [j for j in keep_joints if j not in names]
    if missing:
        raise RobotError(f"{source.name}: no joints {missing}")
    _absolute_meshes(root, package_share)
    _freeze(root, posture, set(keep_joints))
    _add_frames(root, frames)
    for link in root.findall("link"):
        if link.find("inertial") is None:
            _tiny_inertial(link)
    ET.indent(root)
    header = f"<!-- Derived by robots/derived_urdf.py from {source}; do not edit. -->\n"
    return '<?xml version="1.0"?>\n' + header + ET.tostring(root, encoding="unicode") + "\n"


def derive_urdf(
    name: str,
    source: Path,
    package_share: Path,
    keep_joints: tuple[str, ...],
    posture: Mapping[str, float],
    frames: tuple[FrameLink, ...],
) -> Path:
    """Write (once) the derived URDF of ``source`` into the cache folder; returns its path.

    Args: as :func:`derived_urdf_text`, with ``name`` the file's stem.
    """
    recipe = repr((GENERATOR_VERSION, str(package_share), keep_joints, sorted(posture.items()), frames))
    digest = hashlib.sha256(source.read_bytes() + recipe.encode()).hexdigest()[:16]
    path = cache_dir() / f"{name}-{digest}.urdf"
    if path.is_file():
        return path
    text = derived_urdf_text(source, package_share, keep_joints, posture, frames)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".urdf.tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)  # atomic: concurrent runs never read a half-written file
    return path
