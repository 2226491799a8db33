"""Registration of the 18-keypoint model on synthetic captures with known keypoints."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose import synthetic
from hullpose.io.capture import open_capture
from hullpose.evaluation import evaluate_arrays
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES, read_keypoints
from hullpose.pipeline import PipelineOptions, Reconstructor
from hullpose.body import register
from hullpose.body.cues import surface_voxels
from hullpose.body.curves import sphere_fit
from hullpose.body.extremities import FLOOR_REACH, FLOOR_SLOPE, FLOOR_WEIGHT, floor_penalty
from hullpose.body.proportions import ANKLE_HEIGHT
from hullpose.hull.volume import Volume


@pytest.fixture(scope="module")
def raise_arms_capture(tmp_path_factory):
    return synthetic.write_capture(tmp_path_factory.mktemp("reg") / "raise_arms", motion="raise_arms", frames=4, cameras=8, size=(640, 480), rgb=False, seed=3)


def _reconstructed(path):
    cap = open_capture(path)
    rec = Reconstructor(cap, PipelineOptions(grid_height=128))
    return [rec.keypoints(f) for f in cap.frames]


@pytest.fixture(scope="module")
def raise_arms(raise_arms_capture):
    _, gt, _ = read_keypoints(raise_arms_capture / "gt" / "keypoints3d.json")
    return _reconstructed(raise_arms_capture), gt


def test_every_keypoint_is_found_with_a_confidence(raise_arms):
    results, _ = raise_arms
    for r in results:
        assert r.status == "ok", r.reason
        assert r.keypoints.shape == (18, 4)
        assert np.all((r.keypoints[:, 3] > 0) & (r.keypoints[:, 3] <= 1))


def test_head_trunk_and_legs_are_accurate(raise_arms):
    results, gt = raise_arms
    ev = evaluate_arrays(np.stack([r.keypoints for r in results]), gt)
    for name in ("head", "pelvis", "left_knee", "right_knee", "left_ankle", "right_ankle", "left_foot", "right_foot", "left_hip", "right_hip"):
        assert ev.per_keypoint_mm[name] < 60, (name, ev.per_keypoint_mm[name])
    assert ev.swapped == 0.0
    assert ev.mpjpe_mm < 150


def test_left_and_right_are_the_persons_own(raise_arms):
    results, gt = raise_arms
    # the generator's person faces +y, so their left is -x
    for r, g in zip(results, gt):
        for side in ("hip", "knee", "ankle", "foot"):
            left, right = r.keypoints[INDEX[f"left_{side}"], 0], r.keypoints[INDEX[f"right_{side}"], 0]
            assert left < right, side
        assert g[INDEX["left_hip"], 0] < g[INDEX["right_hip"], 0]


def test_hips_are_a_rigid_pelvis_across_the_trunk(raise_arms):
    """The hip-joint centres are 2 x HIP_HALF_SEPARATION of the estimated stature apart, perpendicular to
    the trunk (shoulders' midpoint to hips' midpoint)."""
    from hullpose.body.proportions import HIP_HALF_SEPARATION

    results, _ = raise_arms
    for r in results:
        k = r.keypoints[:, :3]
        lh, rh = k[INDEX["left_hip"]], k[INDEX["right_hip"]]
        trunk = (k[INDEX["left_shoulder"]] + k[INDEX["right_shoulder"]]) / 2 - (lh + rh) / 2
        sep = np.linalg.norm(lh - rh)
        assert 2 * HIP_HALF_SEPARATION * 1.4 < sep < 2 * HIP_HALF_SEPARATION * 2.1  # a 1.4-2.1 m person
        assert abs((lh - rh) @ trunk) / (sep * np.linalg.norm(trunk)) < 1e-6
        np.testing.assert_allclose(k[INDEX["pelvis"]], (lh + rh) / 2, atol=1e-9)


def test_folded_knee_is_placed_by_the_bone_lengths():
    from hullpose.body.limbs import folded_knee

    hip = np.array([0.0, 0.0, 0.5])
    # knee included angle 60 deg (deep squat): hip-ankle span = 2 T sin(30 deg) = T
    true_knee = hip + 0.4 * np.array([1.0, 0.0, 0.0])
    ankle = true_knee + 0.4 * np.array([-0.5, 0.0, -np.sqrt(3) / 2])
    inside = (hip + ankle) / 2 + np.array([0.1, 0.0, 0.05])  # a branch's knee inside the fold
    knee = folded_knee(hip, inside, ankle, 0.4, 0.4)
    np.testing.assert_allclose(np.linalg.norm(knee - hip), 0.4)
    np.testing.assert_allclose(np.linalg.norm(knee - ankle), 0.4)
    np.testing.assert_allclose(knee, true_knee, atol=0.02)  # on the branch knee's side of the fold
    # bent less than a right angle (included angle 120 deg): the branch's bend is trusted
    ankle_120 = true_knee + 0.4 * np.array([0.5, 0.0, -np.sqrt(3) / 2])
    assert folded_knee(hip, true_knee, ankle_120, 0.4, 0.4) is None


def test_hips_midpoint_is_centred_front_to_back_in_the_hull():
    from hullpose.body.trunk import centre_front_to_back

    H = 100.0
    g = np.stack(np.meshgrid(np.arange(-10, 11), np.arange(-6, 7), np.arange(-20, 21), indexing="ij"), -1).reshape(-1, 3)
    pelvis = g.astype(float)  # a box: 20 wide (x), 12 deep (y), 40 tall (z), centred on 0
    hand = np.array([[0.0, 30.0, 0.0]]) + np.zeros((50, 3))  # something held far in front: not the pelvis
    sub = np.concatenate([pelvis, hand])
    up, lateral = np.array([0.0, 0, 1]), np.array([5.0, 0, 0])
    mid = np.array([1.0, 4.0, 0.5])
    out = centre_front_to_back(sub, mid, up, lateral, H)
    np.testing.assert_allclose(out, [1.0, 0.0, 0.5], atol=1e-9)  # only the front-to-back coordinate moves
    # nothing of the hull around it: unchanged
    np.testing.assert_array_equal(centre_front_to_back(sub + 500.0, mid, up, lateral, H), mid)


def test_hips_midpoint_is_not_pulled_forward_by_a_raised_thigh():
    """A thigh raised forward from the right hip (a kick, a squat) lies in the pelvis's section in front
    of the joint: with the thigh's hip and knee given, its outer part is left out and the midpoint stays
    centred on the pelvis; a hanging thigh, below the section, changes nothing."""
    from hullpose.body.trunk import centre_front_to_back

    H = 100.0
    g = np.stack(np.meshgrid(np.arange(-10, 11), np.arange(-6, 7), np.arange(-20, 21), indexing="ij"), -1).reshape(-1, 3)
    pelvis = g.astype(float)
    hip, knee = np.array([-5.0, 0.0, 0.0]), np.array([-5.0, 24.0, 0.0])  # the thigh straight forward
    thigh = _cylinder(hip, knee, 5.0)
    sub = np.unique(np.concatenate([pelvis, thigh]), axis=0)
    up, lateral, mid = np.array([0.0, 0, 1]), np.array([5.0, 0, 0]), np.array([0.0, 3.0, 0.0])
    pulled = centre_front_to_back(sub, mid, up, lateral, H)
    kept = centre_front_to_back(sub, mid, up, lateral, H, [(hip, knee)])
    assert pulled[1] > 0.02 * H  # the thigh's points pull the midpoint forward (2.4)...
    assert abs(kept[1]) < 0.01 * H  # ...unless its outer part is left out (0.8 behind)
    hanging = (np.array([5.0, 0.0, 0.0]), np.array([5.0, 0.0, -40.0]))
    np.testing.assert_allclose(centre_front_to_back(sub, mid, up, lateral, H, [(hip, knee), hanging]), kept)


def test_hips_turn_with_the_pelvis_section_not_with_the_legs():
    from hullpose.body.trunk import pelvis_lateral

    H = 100.0
    g = np.stack(np.meshgrid(np.arange(-12, 13), np.arange(-12, 13), np.arange(-6, 7), indexing="ij"), -1).reshape(-1, 3).astype(float)
    up, legs_right = np.array([0.0, 0, 1]), np.array([1.0, 0.2, 0.0])  # the legs' facing, tilted out of the horizontal
    oval = g[(g[:, 0] / 10.0) ** 2 + (g[:, 1] / 6.5) ** 2 <= 1.0]  # 20 wide, 13 deep: a pelvis's section
    turn = np.radians(35.0)
    rot = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
    got = pelvis_lateral(oval @ rot.T, np.zeros(3), up, legs_right, H)
    assert got @ up == pytest.approx(0.0, abs=1e-9) and np.linalg.norm(got) == pytest.approx(1.0)
    assert np.degrees(np.arccos(min(got @ rot[:, 0], 1.0))) < 3.0  # along the turned pelvis, on the legs' right
    flipped = pelvis_lateral(oval @ rot.T, np.zeros(3), up, -legs_right, H)
    np.testing.assert_allclose(flipped, -got)  # the legs say which end is the right
    round_section = g[(g[:, 0] / 8.0) ** 2 + (g[:, 1] / 8.0) ** 2 <= 1.0]
    expected = np.array([1.0, 0.2, 0.0]) / np.linalg.norm([1.0, 0.2, 0.0])
    np.testing.assert_allclose(pelvis_lateral(round_section, np.zeros(3), up, legs_right, H), expected)  # says nothing
    np.testing.assert_allclose(pelvis_lateral(oval + 500.0, np.zeros(3), up, legs_right, H), expected)  # nothing there


def test_shoulders_turn_with_the_shoulder_girdle_not_with_the_legs():
    """A chest turned 40 degrees from the legs' facing, with an arm held forward before it: the shoulder
    line follows the chest, and the legs only say which end is the right."""
    from hullpose.body.trunk import shoulder_lateral

    H = 100.0
    g = np.stack(np.meshgrid(np.arange(-16, 17), np.arange(-16, 17), np.arange(70, 86), indexing="ij"), -1).reshape(-1, 3).astype(float)
    girdle = g[(g[:, 0] / 14.0) ** 2 + (g[:, 1] / 5.0) ** 2 <= 1.0]  # 28 wide, 10 deep, from z 70 to 85
    arm = np.stack(np.meshgrid(np.arange(-3, 4), np.arange(6, 40), np.arange(78, 82), indexing="ij"), -1).reshape(-1, 3).astype(float)
    turn = np.radians(40.0)
    rot = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
    neck, pelvis, legs_right = np.array([0.0, 0, 85]), np.array([0.0, 0, 50]), np.array([1.0, 0.0, 0.0])
    got = shoulder_lateral(np.concatenate([girdle, arm]) @ rot.T, neck, pelvis, legs_right, H)
    assert got[2] == pytest.approx(0.0, abs=1e-9) and np.linalg.norm(got) == pytest.approx(1.0)
    assert np.degrees(np.arccos(min(got @ rot[:, 0], 1.0))) < 3.0
    np.testing.assert_allclose(shoulder_lateral(girdle @ rot.T, neck, pelvis, -legs_right, H), -got, atol=1e-9)
    round_chest = g[(g[:, 0] / 7.0) ** 2 + (g[:, 1] / 7.0) ** 2 <= 1.0]
    np.testing.assert_allclose(shoulder_lateral(round_chest, neck, pelvis, legs_right, H), legs_right)  # says nothing
    np.testing.assert_array_equal(shoulder_lateral(girdle, neck, neck, legs_right, H), np.zeros(3))  # no trunk


def test_a_shoulder_is_not_pulled_forward_by_its_arm_held_out_in_front():
    from hullpose.body.trunk import shoulders

    H = 100.0
    g = np.stack(np.meshgrid(np.arange(-15, 16), np.arange(-6, 7), np.arange(70, 77), indexing="ij"), -1).reshape(-1, 3)
    torso = g.astype(float)  # the chest at shoulder height: 30 wide (x), 12 deep (y, forward +y)
    a = np.stack(np.meshgrid(np.arange(9, 15), np.arange(7, 41), np.arange(71, 76), indexing="ij"), -1).reshape(-1, 3)
    arm = a.astype(float)  # the right arm (+x) held forward at shoulder height
    sub = np.concatenate([torso, arm])
    left, right = shoulders(sub, np.array([0.0, 0, 80]), np.array([0.0, 0, 50]), np.array([1.0, 0, 0]), H)
    assert abs(right[1]) < 2.0 and abs(left[1]) < 2.0  # both at the chest's mid-depth
    assert right[0] > 5 and left[0] < -5  # on the person's own sides


def _cylinder(a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """The integer points within ``radius`` of the segment ``a`` -> ``b``."""
    lo, hi = np.floor(np.minimum(a, b) - radius), np.ceil(np.maximum(a, b) + radius)
    box = np.stack(np.meshgrid(*[np.arange(lo[i], hi[i] + 1) for i in range(3)], indexing="ij"), -1).reshape(-1, 3)
    u = np.clip((box - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return box[np.linalg.norm(box - a - u[:, None] * (b - a), axis=1) <= radius]


def test_a_shoulder_is_not_pulled_forward_by_its_upper_arm_raised_before_it():
    """An upper arm raised forward and out from the right shoulder crosses the shoulder's section: with
    the elbow found on the arm, that arm's points do not pull the joint forward; a hanging elbow, near the
    trunk, changes nothing."""
    from hullpose.body.trunk import shoulders

    H = 200.0
    g = np.stack(np.meshgrid(np.arange(-31, 32), np.arange(-16, 17), np.arange(140, 154), indexing="ij"), -1).reshape(-1, 3).astype(float)
    torso = g[(g[:, 0] / 31.0) ** 2 + (g[:, 1] / 15.0) ** 2 <= 1]  # the chest at shoulder height, mid-depth at y = 0
    elbow = np.array([60.0, 24.0, 146.0])  # 0.32 H from the trunk's axis
    sub = np.unique(np.concatenate([torso, _cylinder(np.array([22.0, 0.0, 146.0]), elbow, 9.0)]), axis=0)
    neck, pelvis, right = np.array([0.0, 0, 160]), np.array([0.0, 0, 100]), np.array([1.0, 0, 0])
    hanging = np.array([-28.0, 0.0, 100.0])  # 0.14 H from the axis
    _, pulled = shoulders(sub, neck, pelvis, right, H)
    left, kept = shoulders(sub, neck, pelvis, right, H, (hanging, elbow))
    assert pulled[1] > 0.025 * H  # the arm's points pull the joint forward...
    assert abs(kept[1]) < 0.01 * H  # ...unless its upper arm is left out
    assert kept[0] == pytest.approx(pulled[0])  # the lateral place is the section's edge either way
    np.testing.assert_allclose(left, shoulders(sub, neck, pelvis, right, H)[0])


def test_the_neck_is_the_middle_of_its_flat_stretch_not_its_thinnest_voxel():
    """A neck whose radius is flat over 40 voxels, with the chin above and the shoulders below: the neck
    lies at the stretch's middle, and a dip of a tenth of a voxel at either end (the hull's voxels) does
    not move it there, as it moves the thinnest point."""
    from hullpose.body.trunk import neck_arc

    H = 300.0
    arc = np.arange(0.0, 160.0)
    radius = np.maximum.reduce([np.full_like(arc, 12.0), 12.0 + 0.5 * (60.0 - arc), 12.0 + 0.8 * (arc - 100.0)])
    assert neck_arc(arc, radius, H) == pytest.approx(80.0, abs=2.0)  # the middle of 60..100
    for end in (61, 99):
        dipped = radius.copy()
        dipped[end] -= 0.1
        assert abs(arc[np.argmin(dipped)] - 80.0) >= 19  # the thinnest point jumps to that end...
        assert neck_arc(arc, dipped, H) == pytest.approx(80.0, abs=2.5)  # ...the neck's middle does not
    steep = 12.0 + 0.4 * np.abs(arc - 30.0)  # a sharp waist has its middle at its thinnest point
    assert neck_arc(arc, steep, H) == pytest.approx(30.0, abs=1.0)


def test_an_elbow_is_not_taken_at_the_turn_of_the_arm_into_the_torso():
    """An arm hanging straight whose branch turns into the torso a little above the elbow's expected
    place: the elbow goes where the proportions put it, not to that turn."""
    from hullpose.body import RegistrationParams
    from hullpose.body.limbs import arm_joints
    from hullpose.body.proportions import FOREARM, HAND

    H = 200.0
    across = np.stack([np.arange(0, 56), np.zeros(56), np.zeros(56)], axis=1)  # from the torso's axis out
    down = np.stack([np.full(65, 55), np.zeros(65), -np.arange(1, 66)], axis=1)  # then straight down
    pts = np.concatenate([across, down]).astype(float)
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    arm = arm_joints(list(range(len(pts))), pts, arc, lambda *a: None, 2.0, H, RegistrationParams())
    expect = arc[-1] - 0.8 * HAND * H - FOREARM * H  # ~73.5: 18.5 below the turn at 55
    elbow, confidence = arm.middle
    assert confidence == 0.6
    np.testing.assert_allclose(elbow, [55, 0, -(expect - 55)], atol=1.5)
    hand, confidence = arm.end  # no hull to take the hand's centroid from: the branch's end
    assert confidence == 0.5 and np.allclose(hand, pts[-1], atol=1.0)


def test_feet_stand_on_the_floor_not_on_a_four_camera_rings_phantom_leg(tmp_path):
    """Four cameras at right angles see a walker's crossed legs as a 2 x 2 grid of columns: two real legs
    and two phantoms, whose paths part from a real leg's halfway down the thigh and whose ends hang above
    the floor. The feet are the real ones in at least nine frames in ten (at a fixed small weight for
    standing lowest, a phantom and one real foot were taken for the feet in over half of the frames)."""
    root = synthetic.write_capture(tmp_path / "walk4", motion="walk", frames=40, cameras=4, size=(480, 360), rgb=False)
    cap = open_capture(root)
    rec = Reconstructor(cap)
    gt_frames, gt, _ = read_keypoints(root / "gt" / "keypoints3d.json")
    feet = [INDEX["left_foot"], INDEX["right_foot"]]
    on_their_feet = []
    for f in cap.frames[::2]:
        found = rec.keypoints(f).keypoints[feet, :3]
        truth = gt[gt_frames.index(f), feet, :3]
        nearest = np.nanmin(np.linalg.norm(truth[:, None] - found[None], axis=2), axis=1)  # either labelling
        on_their_feet.append(bool(np.all(nearest < 0.1)))
    assert np.mean(on_their_feet) >= 0.9, on_their_feet


def test_standing_lowest_counts_most_just_above_an_ankles_height():
    """Within an ankle's height every end stands on the floor (a toe, a heel: the geodesic cues choose);
    above it each voxel of height costs FLOOR_WEIGHT more, levelling off above knee height, so a kicked
    foot is not given up for a hand held a little lower."""
    stature0 = 200.0
    ankle = ANKLE_HEIGHT * stature0
    def slope(h):
        return floor_penalty(h + 0.5, stature0) - floor_penalty(h - 0.5, stature0)
    assert floor_penalty(0.0, stature0) == 0.0
    assert slope(0.5 * ankle) == pytest.approx(FLOOR_SLOPE)
    assert slope(ankle + 2.0) == pytest.approx(FLOOR_SLOPE + FLOOR_WEIGHT, rel=0.05)
    assert slope(ankle + 2 * FLOOR_REACH * stature0) < FLOOR_SLOPE + 0.2 * FLOOR_WEIGHT
    assert floor_penalty(150.0, stature0) - FLOOR_SLOPE * 150.0 < FLOOR_WEIGHT * FLOOR_REACH * stature0


def test_sphere_fit_recovers_a_sphere():
    rng = np.random.default_rng(1)
    d = rng.normal(size=(500, 3))
    pts = np.array([1.0, -2.0, 3.0]) + 4.0 * d / np.linalg.norm(d, axis=1, keepdims=True)
    c, r, res = sphere_fit(pts)
    assert np.allclose(c, [1, -2, 3], atol=1e-6) and r == pytest.approx(4.0) and res < 1e-6


def test_surface_voxels_of_a_cube_are_its_shell():
    occ = np.zeros((7, 7, 7), bool)
    occ[1:6, 1:6, 1:6] = True
    assert len(surface_voxels(occ)) == 5**3 - 3**3


@pytest.mark.parametrize("seed", range(5))
def test_surface_voxels_match_a_padded_erosion(seed):
    """Random blobs touching the grid's faces: the voxels with an empty (or off-grid) 6-neighbour, in C order."""
    occ = np.random.default_rng(seed).random((9, 11, 13)) < 0.7
    occ[:, :, 0] = True  # a full face: off-grid counts as outside
    p = np.pad(occ, 1)
    inner = p[1:-1, 1:-1, 1:-1].copy()
    for axis in range(3):
        for step in (1, -1):
            inner &= np.roll(p, step, axis=axis)[1:-1, 1:-1, 1:-1]
    np.testing.assert_array_equal(surface_voxels(occ), np.argwhere(occ & ~inner))
    assert len(surface_voxels(np.zeros((3, 4, 5), bool))) == 0


def test_empty_skeleton_gives_no_keypoints_and_a_reason():
    occ = np.zeros((10, 10, 10), bool)
    vol = Volume(occ, np.zeros(3), 0.01)
    hull = Volume(occ.copy(), np.zeros(3), 0.01)
    hull.occupancy[4:6, 4:6, 4:6] = True
    reg = register(vol, hull)
    assert np.all(reg.keypoints[:, 3] == 0) and reg.reason
    assert len(KEYPOINT_NAMES) == reg.keypoints.shape[0]


def _rule4_with(monkeypatch, terms: dict, fits: dict):
    """find_head over candidates with given graph terms (centrality, branch) and sphere fits (radius,
    residual), at stature0 = 1; returns the head, its margin and the candidates that were fitted."""
    from hullpose.body import head as rule4

    fitted = []
    monkeypatch.setattr(rule4, "upper_extremities", lambda ev, ends: list(ends))
    monkeypatch.setattr(rule4, "graph_terms", lambda ev, n, ends, s: terms[n])

    def fit(ev, point, reach):
        fitted.append(int(point[0]))
        return fits[int(point[0])]

    monkeypatch.setattr(rule4, "_head_fit", fit)

    class Ends:
        def end_point(self, n):
            return np.array([float(n), 0.0, 0.0])

    head, margin = rule4.find_head(Ends(), list(terms), 1.0)
    return head, margin, fitted


def test_rule4_says_how_far_the_next_best_head_scores(monkeypatch):
    """The margin is the next best candidate's score less the head's, inf beyond HEAD_MARGIN; a rival
    whose graph terms alone already lose, but by less than the margin, is fitted to know it."""
    from hullpose.body.head import HEAD_FIT_RADIUS as r  # a sphere of a head's size: no size term
    from hullpose.body.head import HEAD_MARGIN

    head, margin, _ = _rule4_with(monkeypatch, {1: (3.0, 0.8), 2: (3.0, 0.2)}, {1: (r, 0.2 * r), 2: (r, 0.2 * r)})
    assert head == 1 and margin == np.inf  # scores 2.4 and 3.0
    head, margin, fitted = _rule4_with(monkeypatch, {1: (2.9, 0.8), 2: (3.25, 0.8)}, {1: (r, 0.3 * r), 2: (r, 0.0)})
    assert head == 1 and margin == pytest.approx(0.05) and margin < HEAD_MARGIN  # scores 2.4 and 2.45
    assert fitted == [1, 2]  # graph terms 2.1 and 2.45: the second loses by 0.05 before its fit
    head, margin, fitted = _rule4_with(monkeypatch, {1: (2.9, 0.8), 2: (3.5, 0.8)}, {1: (r, 0.3 * r), 2: (r, 0.0)})
    assert head == 1 and margin == np.inf and fitted == [1]  # graph terms 2.7: not fitted


def test_an_ambiguous_head_lowers_the_trunk_tops_confidence_only(monkeypatch, raise_arms, raise_arms_capture):
    """A frame whose rule 4 had a close rival: the head, neck, chest and shoulders come with a third of
    their confidence, every other keypoint and every position as before, and a note says why."""
    from hullpose.body import registration
    from hullpose.body.registration import AMBIGUOUS_HEAD, TRUNK_TOP

    sure, _ = raise_arms
    real = registration.find_head
    monkeypatch.setattr(registration, "find_head", lambda *a: (real(*a)[0], 0.05))
    top = [INDEX[n] for n in TRUNK_TOP]
    rest = [k for k in range(18) if k not in top]
    for r0, r1 in zip(sure, _reconstructed(raise_arms_capture)):
        np.testing.assert_allclose(r1.keypoints[:, :3], r0.keypoints[:, :3])
        np.testing.assert_allclose(r1.keypoints[top, 3], r0.keypoints[top, 3] * AMBIGUOUS_HEAD)
        np.testing.assert_allclose(r1.keypoints[rest, 3], r0.keypoints[rest, 3])
        assert any("head ambiguous" in n for n in r1.notes)
