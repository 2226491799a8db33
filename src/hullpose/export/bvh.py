"""BVH (Biovision hierarchy) export of a skeleton's motion, as Blender's importer reads it.

Conventions:

- Axes: Y up. World ``(x, y, z)`` with +z up becomes ``(X, Y, Z) = (x, z, -y)``: the rest T-pose faces +Z
  with the person's left along +X, the usual BVH pose. Blender's importer (forward -Z, up Y, its defaults)
  turns it back into the capture's own world axes.
- Units: metres (converted from the result's units); Blender imports them 1:1 at its default scale.
- Hierarchy: the skeleton's joints (:data:`~hullpose.body.kinematics.JOINT_NAMES`), the pelvis the root;
  offsets are the sequence's bone lengths along the rest directions. The leaves (head, hands, feet) are the
  ``End Site`` of their parents (neck, elbows, ankles); ``spine`` and ``neck_base`` have zero offsets.
- Channels: the root ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every other joint
  ``Zrotation Xrotation Yrotation``, degrees. Read left to right, a joint's local rotation is
  ``Rz(z) @ Rx(x) @ Ry(y)``; a point's parent coordinates are ``offset + R @ child coordinates``.
- Frame Time: the frame step over the capture's fps, with every digit of the float (so that 1 / it gives
  the fps back: Blender's importer sets the scene's rate from it).

Axis legend: F frames, J = 20 joints.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hullpose.body.kinematics import JOINT_NAMES, PARENT
from hullpose.export._common import metres_per_unit, y_up_matrix
from hullpose.io.atomic import write_text_atomically
from hullpose.io.skeleton_file import Motion

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
#: scipy's name of the Euler sequence of the channels (upper case: intrinsic, R = Rz @ Rx @ Ry).
EULER_ORDER = "ZXY"


def children(j: int) -> list[int]:
    """The joints whose parent is ``j``, in hierarchy order."""
    return [c for c, p in enumerate(PARENT) if p == j]


def channel_joints() -> list[int]:
    """The joints written as ``ROOT``/``JOINT`` (every joint but the leaves), in the file's depth-first order."""
    order: list[int] = []

    def visit(j: int) -> None:
        if children(j):
            order.append(j)
            for c in children(j):
                visit(c)

    visit(PARENT.index(-1))
    return order


def _number(v: float) -> str:
    return f"{v:.6f}".rstrip("0").rstrip(".") if abs(v) >= 5e-7 else "0"


def _vector(v: np.ndarray) -> str:
    return " ".join(_number(float(x)) for x in v)


def hierarchy_lines(offsets: np.ndarray) -> list[str]:
    """The ``HIERARCHY`` section for (J, 3) offsets in the file's axes and units."""
    lines = ["HIERARCHY"]

    def visit(j: int, depth: int) -> None:
        pad = "  " * depth
        root = PARENT[j] < 0
        channels = ROOT_CHANNELS if root else JOINT_CHANNELS
        lines.extend([f"{pad}{'ROOT' if root else 'JOINT'} {JOINT_NAMES[j]}", f"{pad}{{", f"{pad}  OFFSET {_vector(offsets[j])}"])
        lines.append(f"{pad}  CHANNELS {len(channels)} {' '.join(channels)}")
        for c in children(j):
            if children(c):
                visit(c, depth + 1)
            else:  # a leaf: its parent's End Site
                lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {_vector(offsets[c])}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    visit(PARENT.index(-1), 0)
    return lines


def euler_degrees(rotations: np.ndarray) -> np.ndarray:
    """(..., 3) the ``Zrotation Xrotation Yrotation`` angles, degrees, of rotation matrices (..., 3, 3)."""
    m = np.asarray(rotations, float)
    with warnings.catch_warnings():  # gimbal lock: scipy still returns angles that give the same rotation
        warnings.simplefilter("ignore", UserWarning)
        angles = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_euler(EULER_ORDER, degrees=True)
    return angles.reshape(m.shape[:-2] + (3,))


def motion_rows(motion: Motion, axes: np.ndarray, scale: float) -> np.ndarray:
    """(F, 3 + 3 * joints) channel values per frame: the root position (file axes and units), then each
    channel joint's Euler angles of its local rotation conjugated into the file's axes."""
    local = axes @ motion.rotations @ axes.T
    angles = euler_degrees(local[:, channel_joints()])
    root = motion.root @ axes.T * scale
    return np.concatenate([root, angles.reshape(len(root), -1)], axis=1)


def bvh_text(motion: Motion, frame_time: float, units: str = "m", up: str = "+z") -> str:
    """The BVH file of ``motion`` (positions in ``units``, world up ``up``): metres, Y up."""
    axes = y_up_matrix(up)
    scale = metres_per_unit(units)
    offsets = motion.skeleton.offsets @ axes.T * scale
    rows = motion_rows(motion, axes, scale)
    lines = hierarchy_lines(offsets)
    lines += ["MOTION", f"Frames: {len(rows)}", f"Frame Time: {float(frame_time)!r}"]  # every digit: 0.03333333 read back as 30.000003 fps
    lines += [" ".join(_number(float(v)) for v in row) for row in rows]
    return "\n".join(lines) + "\n"


def write_bvh(path: Path, motion: Motion, frame_time: float, *, units: str = "m", up: str = "+z") -> None:
    """Write ``motion`` as a BVH file, atomically."""
    write_text_atomically(Path(path), bvh_text(motion, frame_time, units, up))
