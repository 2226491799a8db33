"""BVH export, read back by bvhio (a BVH parser written elsewhere) and animated by our own forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest

bvhio = pytest.importorskip("bvhio")
from pyglm import glm  # noqa: E402  (bvhio's vector library)

from hullpose.body.kinematics import JOINT_INDEX, JOINT_NAMES, PARENT, joint_keypoints  # noqa: E402
from hullpose.export import export_result, fit_motion, read_markers  # noqa: E402
from hullpose.export._common import y_up_matrix  # noqa: E402
from hullpose.export.fit import FIT_NOTE  # noqa: E402

from export_results import FPS, GAPS, gappy_result, tracked_result, walk_points  # noqa: E402,F401  (fixtures)


def bvh_world_positions(path) -> tuple[dict[str, np.ndarray], float, int]:
    """World positions (F, 3) per joint name (End Sites named after their hullpose leaf), frame time, frames."""
    container = bvhio.readAsBvh(str(path))
    out: dict[str, list] = {}
    leaf_of = {JOINT_NAMES[PARENT[j]]: name for j, name in enumerate(JOINT_NAMES) if j not in PARENT}

    def visit(joint, parent_pos, parent_rot, f):
        key = joint.Keyframes[f]
        pos = parent_pos + parent_rot * key.Position if parent_rot is not None else glm.vec3(key.Position)
        rot = key.Rotation if parent_rot is None else parent_rot * key.Rotation
        out.setdefault(joint.Name, []).append(list(pos))
        if not joint.Children:
            out.setdefault(leaf_of[joint.Name], []).append(list(pos + rot * joint.EndSite))
        for child in joint.Children:
            visit(child, pos, rot, f)

    for f in range(container.FrameCount):
        visit(container.Root, None, None, f)
    return {k: np.array(v) for k, v in out.items()}, container.FrameTime, container.FrameCount


def to_world(bvh_points: np.ndarray) -> np.ndarray:
    """BVH (metres, Y up) back to the capture's world (+z up)."""
    return bvh_points @ y_up_matrix("+z")


def joints_array(positions: dict[str, np.ndarray]) -> np.ndarray:
    return np.stack([to_world(positions[n]) for n in JOINT_NAMES], axis=1)


def test_round_trip_of_the_tracked_skeleton(tracked_result, walk_points):
    out, motion = tracked_result
    notes = []
    path = export_result(out, "bvh", out / "walk.bvh", say=notes.append)
    assert notes == []  # skeleton.json was used, nothing fitted
    positions, frame_time, count = bvh_world_positions(path)
    assert count == len(motion.frames) and 1 / frame_time == pytest.approx(FPS, rel=1e-12)  # the rate back, not 30.000003
    joints = joints_array(positions)
    assert np.abs(joints - motion.joint_positions()).max() < 1e-3
    assert np.linalg.norm(joint_keypoints(joints) - walk_points, axis=-1).max() < 1e-3  # keypoints3d.json


def test_hierarchy_offsets_are_the_bone_lengths_and_leaves_are_end_sites(tracked_result):
    out, motion = tracked_result
    text = export_result(out, "bvh", say=lambda s: None).read_text()
    root = bvhio.readAsBvh(str(out / "motion.bvh")).Root
    assert root.Name == "pelvis" and root.Channels == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    joints = {j.Name: j for j, _, _ in root.layout()}
    assert "head" not in joints and text.count("End Site") == 5
    knee = joints["left_knee"]
    assert knee.Channels == ["Zrotation", "Xrotation", "Yrotation"]
    assert np.allclose(list(knee.Offset), [0, -motion.skeleton.lengths[JOINT_INDEX["left_knee"]], 0], atol=1e-6)  # down is -Y
    assert np.allclose(list(joints["left_hip"].Offset), [motion.skeleton.lengths[JOINT_INDEX["left_hip"]], 0, 0], atol=1e-6)
    assert np.allclose(list(joints["left_ankle"].EndSite), [0, 0, motion.skeleton.lengths[JOINT_INDEX["left_foot"]]], atol=1e-6)  # forward +Z


def test_without_skeleton_json_the_fit_is_said_and_fills_the_gaps(gappy_result, walk_points):
    out, kp = gappy_result
    notes = []
    path = export_result(out, "bvh", say=notes.append)
    assert notes == [FIT_NOTE.format(out=out)]
    joints = joints_array(bvh_world_positions(path)[0])
    assert np.all(np.isfinite(joints))
    assert np.abs(joints - fit_motion(read_markers(out)).joint_positions()).max() < 1e-3
    keypoints = joint_keypoints(joints)
    found = kp[..., 3] > 0
    assert np.linalg.norm(keypoints - walk_points, axis=-1)[found].max() < 1e-3  # rigid bones: the fit is exact
    for row, k in GAPS:  # gaps come from the fit: interpolated in time, near the truth, never zeros
        assert np.linalg.norm(keypoints[row, k]) > 0.1
        assert np.linalg.norm(keypoints[row, k] - walk_points[row, k]) < 0.08


def test_fitted_motion_marks_the_filled_frames(gappy_result):
    out, _ = gappy_result
    motion = fit_motion(read_markers(out))
    gap_rows = {row for row, _ in GAPS}
    assert [i for i, s in enumerate(motion.states) if s == "filled"] == sorted(gap_rows)


def test_round_trip_of_a_tracked_hullpose_run(synthetic_capture, tmp_path):
    from hullpose.cli import EXIT_OK, main
    from hullpose.io.keypoints import read_keypoints

    out = tmp_path / "run"
    assert main(["run", str(synthetic_capture), "-o", str(out), "--grid-height", "64", "--workers", "1", "-q"]) == EXIT_OK
    assert (out / "skeleton.json").is_file()  # hullpose run tracks, and the BVH animates its skeleton
    notes = []
    joints = joints_array(bvh_world_positions(export_result(out, "bvh", say=notes.append))[0])
    _, kp, _ = read_keypoints(out / "keypoints3d.json")
    found = kp[..., 3] > 0
    assert notes == [] and found.any()
    assert np.linalg.norm(joint_keypoints(joints) - kp[..., :3], axis=-1)[found].max() < 1e-3
