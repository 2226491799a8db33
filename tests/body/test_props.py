"""Props: the package's synthetic body beside a box and over a stool. A visual hull carves whatever the
silhouettes hold, so a prop becomes part of the hull; registration must not take it for a limb."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.body import register
from hullpose.hull.carving import visual_hull
from hullpose.io.cameras import CameraGroup
from hullpose.skeleton.anchors import top_peaks
from hullpose.skeleton.thinning import thin_listed
from hullpose.synthetic.body import Capsule, Ellipsoid, body_primitives


@pytest.fixture(scope="module")
def rig() -> CameraGroup:
    return CameraGroup(syn.ring_cameras(8, size=(640, 480)))


def _mpjpe_mm(rig: CameraGroup, primitives: list, truth: np.ndarray) -> float:
    """MPJPE (mm) of one frame reconstructed from the exact silhouettes of ``primitives`` (grid height 128)."""
    hull = visual_hull(rig, syn.render_masks(list(rig), primitives), grid_height=128)
    t = thin_listed(hull.occupancy, fixed=top_peaks(hull.occupancy, rig.up_vector))
    kp = register(hull.with_occupancy(t.skeleton, kind="skeleton", listed=t), hull, up=rig.up_vector, listed=t).keypoints
    assert np.all(kp[:, 3] > 0)
    return float(np.mean(np.linalg.norm(kp[:, :3] - truth, axis=1)) * 1000)


def _box_beside(pelvis: np.ndarray) -> Ellipsoid:
    """A box-sized solid (0.5 x 0.4 x 0.5 m) on the floor, 0.7 m to the person's side."""
    return Ellipsoid("box", np.array([pelvis[0], pelvis[1] + 0.7, 0.25]), np.eye(3), np.array([0.25, 0.2, 0.25]), "shirt")


def _stool_under(pelvis: np.ndarray) -> list:
    """A stool whose seat is just under the pelvis: a flat disc on four 4 cm legs."""
    h = max(pelvis[2] - 0.12, 0.25)
    seat = Ellipsoid("seat", np.array([pelvis[0], pelvis[1], h]), np.eye(3), np.array([0.2, 0.2, 0.03]), "shirt")
    corners = ((0.15, 0.15), (-0.15, 0.15), (0.15, -0.15), (-0.15, -0.15))
    return [seat] + [Capsule(f"leg{i}", np.array([pelvis[0] + dx, pelvis[1] + dy, h]), np.array([pelvis[0] + dx, pelvis[1] + dy, 0.0]), 0.02, "shirt") for i, (dx, dy) in enumerate(corners)]


@pytest.mark.parametrize("motion, frame", [("stand", 0), ("raise_arms", 10)])
def test_a_box_beside_the_person_is_not_a_limb(rig, motion, frame):
    pose = syn.motion_pose(motion, frame, 30.0)
    truth = syn.pose_keypoints(pose)
    alone = _mpjpe_mm(rig, body_primitives(pose), truth)
    beside = _mpjpe_mm(rig, body_primitives(pose) + [_box_beside(truth[3])], truth)
    assert beside <= alone + 10.0, f"{motion}: {alone:.1f} mm alone, {beside:.1f} mm beside a box"


@pytest.mark.parametrize("frame", [15, 25])
def test_a_stool_under_a_squat_is_not_taken_for_legs(rig, frame):
    """The stool's legs reach the floor as the feet do, but are thinner than an ankle (see
    :func:`hullpose.body.extremities.thick_enough`)."""
    pose = syn.motion_pose("squat", frame, 30.0)
    truth = syn.pose_keypoints(pose)
    alone = _mpjpe_mm(rig, body_primitives(pose), truth)
    seated = _mpjpe_mm(rig, body_primitives(pose) + _stool_under(truth[3]), truth)
    assert seated <= alone + 20.0, f"{alone:.1f} mm alone, {seated:.1f} mm on a stool"
