"""Tests of the synthetic capture generator: skeleton, motions, cameras, exact masks, RGB and the capture writer."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from hullpose.io import keypoints as kpmod
from hullpose import synthetic as syn
from hullpose.io.calibration import load_calibration

IDX = {n: i for i, n in enumerate(syn.KEYPOINT_NAMES)}
SIZE = (320, 240)


@pytest.fixture(scope="module")
def cams():
    return syn.ring_cameras(8, size=SIZE)


@pytest.fixture(scope="module")
def cams_distorted():
    return syn.ring_cameras(8, size=SIZE, distortion=-0.22)


def _kp(pose, name):
    return syn.pose_keypoints(pose)[IDX[name]]


def _pixel_lookup(mask, uv):
    """Mask value at the nearest pixel of each projection (False when off the image)."""
    h, w = mask.shape
    u, v = np.rint(uv[:, 0]), np.rint(uv[:, 1])
    ok = np.isfinite(u) & np.isfinite(v) & (u >= 0) & (v >= 0) & (u < w) & (v < h)
    out = np.zeros(len(uv), bool)
    out[ok] = mask[v[ok].astype(int), u[ok].astype(int)]
    return out


POSES = [("stand", 0), ("walk", 7), ("walk", 20), ("raise_arms", 30), ("squat", 45), ("squat", 20)]


# --- skeleton -----------------------------------------------------------------------------------------------------
def test_names_come_from_the_keypoints_module():
    assert syn.KEYPOINT_NAMES is kpmod.KEYPOINT_NAMES
    assert syn.pose_keypoints(None).shape == (18, 3)


@pytest.mark.parametrize("height", [1.55, 1.75, 1.95])
def test_standing_proportions(height):
    pose = syn.default_pose(height)
    kp = syn.pose_keypoints(pose)
    prims = syn.body_primitives(pose)
    top = max(p.aabb()[1][2] for p in prims)
    bottom = min(p.aabb()[0][2] for p in prims)
    assert top == pytest.approx(height, rel=0.01)
    assert bottom == pytest.approx(0.0, abs=1e-9)
    z = {n: kp[i, 2] / height for n, i in IDX.items()}
    assert z["head"] == pytest.approx(0.934, abs=0.02)
    assert z["chest"] == pytest.approx(0.80, abs=0.03)
    assert z["pelvis"] == pytest.approx(0.53, abs=0.03)
    assert z["left_knee"] == pytest.approx(0.285, abs=0.02)
    assert z["left_ankle"] == pytest.approx(0.039, abs=0.01)
    order = ["head", "neck", "chest", "pelvis", "left_knee", "left_ankle", "left_foot"]
    assert all(z[a] > z[b] for a, b in zip(order, order[1:]))
    # definitions of the midpoint keypoints
    np.testing.assert_allclose(kp[IDX["chest"]], (kp[IDX["left_shoulder"]] + kp[IDX["right_shoulder"]]) / 2, atol=1e-12)
    np.testing.assert_allclose(kp[IDX["pelvis"]], (kp[IDX["left_hip"]] + kp[IDX["right_hip"]]) / 2, atol=1e-12)
    # shoulder and hip widths
    assert np.linalg.norm(kp[IDX["left_shoulder"]] - kp[IDX["right_shoulder"]]) / height == pytest.approx(0.2, abs=0.03)
    assert np.linalg.norm(kp[IDX["left_hip"]] - kp[IDX["right_hip"]]) / height == pytest.approx(0.1, abs=0.03)
    # facing +y: the person's right is +x (forward x up), their left -x
    for n, i in IDX.items():
        if n.startswith("left_"):
            assert kp[i, 0] < -0.02, n
        elif n.startswith("right_"):
            assert kp[i, 0] > 0.02, n
        else:
            assert abs(kp[i, 0]) < 1e-9, n
    # the foot keypoint is ahead of and below the ankle
    for side in ("left", "right"):
        d = kp[IDX[f"{side}_foot"]] - kp[IDX[f"{side}_ankle"]]
        assert d[1] > 0.03 and d[2] < -0.02
    # bones are symmetric and scale with the height
    length = {b: np.linalg.norm(kp[IDX[b[0]]] - kp[IDX[b[1]]]) for b in syn.BONES}
    for (a, b), L in length.items():
        assert L > 0.02 * height
        if "left" in a + b:
            mirror = (a.replace("left", "right"), b.replace("left", "right"))
            assert L == pytest.approx(length[mirror], rel=1e-9)
    assert length[("left_hip", "left_knee")] / height == pytest.approx(0.245, abs=0.01)
    assert length[("left_shoulder", "left_elbow")] / height == pytest.approx(0.186, abs=0.01)


def test_yaw_and_root():
    pose = {"root": (1.0, -0.5), "root_yaw": 90.0}  # faces -x, so the person's right is +y
    kp = syn.pose_keypoints(pose)
    pelvis = kp[IDX["pelvis"]]
    assert pelvis[:2] == pytest.approx([1.0, -0.5])
    assert kp[IDX["right_hip"], 1] > pelvis[1] + 0.05 > kp[IDX["left_hip"], 1] + 0.1
    foot = kp[IDX["right_foot"]] - kp[IDX["right_ankle"]]
    assert foot[0] < -0.03 and abs(foot[1]) < 1e-9
    # fixed root height
    kp2 = syn.pose_keypoints({"root": (0.0, 0.0, 1.2)})
    assert kp2[IDX["pelvis"], 2] == pytest.approx(1.2)


def test_joint_angle_directions():
    base = syn.pose_keypoints(None)
    arm = syn.pose_keypoints({"right_shoulder_abduction": 90.0})
    assert arm[IDX["right_hand"], 0] > base[IDX["right_hand"], 0] + 0.5  # raised sideways, outwards (+x)
    assert arm[IDX["right_hand"], 2] == pytest.approx(arm[IDX["right_shoulder"], 2], abs=1e-9)
    fwd = syn.pose_keypoints({"left_shoulder_flexion": 90.0, "left_hip_flexion": 45.0, "left_knee_flexion": 45.0})
    assert fwd[IDX["left_hand"], 1] > 0.5  # forwards is +y
    assert fwd[IDX["left_knee"], 1] > 0.25
    assert fwd[IDX["left_ankle"], 1] == pytest.approx(fwd[IDX["left_knee"], 1], abs=1e-9)  # shank vertical again
    lean = syn.pose_keypoints({"spine_lean": 30.0})
    assert lean[IDX["head"], 1] > 0.3
    with pytest.raises(ValueError, match="unknown pose keys"):
        syn.pose_keypoints({"left_elbow_flex": 10.0})
    with pytest.raises(ValueError, match="unknown motion"):
        syn.motion_pose("dance", 0)


@pytest.mark.parametrize("motion,frame", POSES)
def test_keypoints_lie_inside_the_body(motion, frame):
    pose = syn.motion_pose(motion, frame)
    kp = syn.pose_keypoints(pose)
    prims = syn.body_primitives(pose)
    assert syn.body_contains(prims, kp).all()
    assert syn.body_contains(prims, kp, margin=-0.01).all()  # not just on the surface
    assert min(p.aabb()[0][2] for p in prims) == pytest.approx(0.0, abs=1e-9)  # on the floor, not below


# --- motions -----------------------------------------------------------------------------------------------------
def test_squat_keeps_the_feet_on_the_floor():
    ankles, pelvis_z = [], []
    for f in range(0, 91, 3):
        pose = syn.motion_pose("squat", f, 30.0, root=(0.3, -0.2))
        kp = syn.pose_keypoints(pose)
        for p in syn.body_primitives(pose):
            lo = p.aabb()[0][2]
            assert lo >= -1e-9
            if p.name.endswith("_foot"):  # flat on the floor: both ends of the foot capsule at the radius
                assert lo == pytest.approx(0.0, abs=1e-9)
                assert p.a[2] == pytest.approx(p.b[2], abs=1e-9)
        ankles.append(kp[[IDX["left_ankle"], IDX["right_ankle"]]])
        pelvis_z.append(kp[IDX["pelvis"], 2])
    ankles = np.array(ankles)
    np.testing.assert_allclose(ankles, np.broadcast_to(ankles[:1], ankles.shape), atol=1e-9)  # feet do not move
    np.testing.assert_allclose(ankles[0].mean(axis=0)[:2], [0.3, -0.2], atol=1e-9)
    assert pelvis_z[0] - min(pelvis_z) > 0.35  # a real squat
    assert pelvis_z[-1] == pytest.approx(pelvis_z[0], abs=1e-6)  # and back up after 3 s


def test_walk_moves_along_the_heading_with_alternating_legs():
    yaw = 30.0
    heading = np.array([-np.sin(np.radians(yaw)), np.cos(np.radians(yaw)), 0.0])
    kps = []
    for f in range(0, 67):
        pose = syn.motion_pose("walk", f, 30.0, yaw=yaw, root=(0.5, 0.0))
        kps.append(syn.pose_keypoints(pose))
        feet_low = [p.aabb()[0][2] for p in syn.body_primitives(pose) if p.name.endswith("_foot")]
        assert min(feet_low) == pytest.approx(0.0, abs=1e-6)  # one foot always on the floor
    kps = np.array(kps)
    pelvis = kps[:, IDX["pelvis"]]
    assert pelvis[0, :2] == pytest.approx([0.5, 0.0])
    travel = pelvis[-1] - pelvis[0]
    assert np.linalg.norm(travel[:2]) == pytest.approx(syn.walk_speed() * 66 / 30.0, rel=1e-6)
    assert np.dot(travel[:2], heading[:2]) / np.linalg.norm(travel[:2]) == pytest.approx(1.0, abs=1e-9)
    assert 0.5 < syn.walk_speed() < 1.6
    # legs alternate: the sign of (left foot - right foot) along the heading flips about twice per cycle
    lead = (kps[:, IDX["left_ankle"]] - kps[:, IDX["right_ankle"]]) @ heading
    flips = np.count_nonzero(np.diff(np.sign(lead)) != 0)
    assert 3 <= flips <= 5  # two cycles of 1.1 s in 2.2 s
    # opposite arm swing: the left hand is ahead when the left foot is behind
    hand = (kps[:, IDX["left_hand"]] - kps[:, IDX["right_hand"]]) @ heading
    assert np.corrcoef(hand, lead)[0, 1] < -0.8


def test_raise_arms():
    rest = syn.pose_keypoints(syn.motion_pose("raise_arms", 0))
    up = syn.pose_keypoints(syn.motion_pose("raise_arms", 45))  # t = 1.5 s, the top
    for side in ("left", "right"):
        assert rest[IDX[f"{side}_hand"], 2] < rest[IDX[f"{side}_shoulder"], 2]
        assert up[IDX[f"{side}_hand"], 2] > up[IDX["head"], 2]


# --- cameras and masks --------------------------------------------------------------------------------------------
def test_ring_cameras(cams):
    assert [c.name for c in cams] == [f"{i:02d}" for i in range(1, 9)]
    for c in cams:
        assert c.size == SIZE
        assert np.hypot(*c.center[:2]) == pytest.approx(4.0)
        assert c.center[2] == pytest.approx(2.0)
        np.testing.assert_allclose(c.project(np.array([[0.0, 0.0, 0.9]]))[0], [(SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2], atol=1e-9)
    assert cams[0].center[1] == pytest.approx(4.0)  # camera 01 in front of the person
    c = syn.ring_cameras(3, radius=5.0, height=1.5, size=(100, 80), focal=90.0, distortion=0.05)
    assert c[2].name == "03" and c[0].K[0, 0] == 90.0 and c[0].dist[0] == 0.05


@pytest.mark.parametrize("distorted", [False, True])
@pytest.mark.parametrize("motion,frame", POSES)
def test_masks_contain_every_keypoint(cams, cams_distorted, motion, frame, distorted):
    rig = cams_distorted if distorted else cams
    pose = syn.motion_pose(motion, frame)
    kp = syn.pose_keypoints(pose)
    masks = syn.render_masks(rig, pose)
    for cam, m in zip(rig, masks):
        assert m.shape == (SIZE[1], SIZE[0]) and m.dtype == bool
        assert 300 < m.sum() < m.size // 4
        assert not (m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())  # fully in view
        assert _pixel_lookup(m, cam.project(kp)).all(), (cam.name, motion, frame)


@pytest.mark.parametrize("distorted", [False, True])
@pytest.mark.parametrize("motion,frame", [("stand", 0), ("walk", 10), ("squat", 40), ("raise_arms", 25)])
def test_masks_are_consistent_with_the_geometry(cams, cams_distorted, motion, frame, distorted):
    rig = cams_distorted if distorted else cams
    pose = syn.motion_pose(motion, frame)
    prims = syn.body_primitives(pose)
    masks = syn.render_masks(rig, prims)
    rng = np.random.default_rng(7)
    lo = np.min([p.aabb()[0] for p in prims], axis=0) - 0.4
    hi = np.max([p.aabb()[1] for p in prims], axis=0) + 0.4
    pts = rng.uniform(lo, hi, (40000, 3))
    pts = pts[pts[:, 2] > 0]
    # points at least 2 cm inside the body (more than a pixel's footprint) project into every mask
    inside = pts[syn.body_contains(prims, pts, margin=-0.02)]
    assert len(inside) > 100
    # points at least 15 cm outside are carved away by some camera
    outside = pts[~syn.body_contains(prims, pts, margin=0.15)]
    hit_all = np.ones(len(outside), bool)
    for cam, m in zip(rig, masks):
        assert _pixel_lookup(m, cam.project(inside)).all(), cam.name
        hit_all &= _pixel_lookup(m, cam.project(outside))
    assert not hit_all.any()


def _reference_mask(cam, prims):
    """Brute-force silhouette of a pinhole camera: does the line through each pixel centre pass within the body?

    Also returns how far (metres, or unit-sphere units) each pixel is from flipping, to skip borderline pixels.
    """
    w, h = cam.size
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    d = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], 1) @ np.linalg.inv(cam.K).T @ cam.R
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = cam.center
    slack = np.full(len(d), -np.inf)  # max over primitives of (radius - distance), > 0 means hit
    for p in prims:
        if isinstance(p, syn.Capsule):
            # |(x - o) - ((x - o).d) d|^2 along x = a + s (b - a) is a convex quadratic in s: minimise, clip to [0, 1]
            ab, ao = p.b - p.a, p.a - o
            pa = ao - (d @ ao)[:, None] * d
            pb = ab - (d @ ab)[:, None] * d
            s = np.clip(-np.sum(pa * pb, 1) / np.sum(pb * pb, 1), 0, 1)
            dist = np.linalg.norm(pa + s[:, None] * pb, axis=1)
            slack = np.maximum(slack, p.radius - dist)
        else:
            M = p.axes.T / p.radii[:, None]
            oo, dd = M @ (o - p.center), d @ M.T
            t = -(dd @ oo) / np.sum(dd * dd, 1)
            dist = np.linalg.norm(oo + t[:, None] * dd, axis=1)
            slack = np.maximum(slack, (1.0 - dist) * p.radii.min())
    return (slack > 0).reshape(h, w), np.abs(slack).reshape(h, w)


@pytest.mark.parametrize("motion,frame", [("walk", 12), ("squat", 45)])
def test_masks_are_exact(cams, motion, frame):
    prims = syn.body_primitives(syn.motion_pose(motion, frame))
    for cam, m in zip(cams[:3], syn.render_masks(cams[:3], prims)):
        ref, slack = _reference_mask(cam, prims)
        sure = slack > 1e-7
        assert np.array_equal(m[sure], ref[sure])


# --- RGB ------------------------------------------------------------------------------------------------------------
def test_rgb_is_depth_ordered_over_the_clean_plate(cams):
    pose = syn.motion_pose("squat", 45)  # arms held forwards, in front of the torso for camera 01
    kp = syn.pose_keypoints(pose)
    front = cams[:1]
    img = syn.render_rgb(front, pose, seed=3)[0]
    plate = syn.render_rgb(front, pose, seed=3, person=False)[0]
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    assert np.array_equal(plate, syn.render_background(front, seed=3)[0])
    mask = syn.render_masks(front, pose)[0]
    assert np.array_equal(img[~mask], plate[~mask])  # no noise: the background is untouched
    assert (np.abs(img[mask].astype(int) - plate[mask]).sum(axis=1) > 0).mean() > 0.95
    u, v = np.rint(front[0].project(kp[[IDX["left_hand"]]])[0]).astype(int)
    hand = img[v, u].astype(int)
    assert hand[0] > hand[2] + 40  # skin (reddish), in front of the blue shirt
    stand = syn.render_rgb(front, None, seed=3)[0]
    u, v = np.rint(front[0].project(syn.pose_keypoints(None)[[IDX["chest"]]])[0]).astype(int)
    assert stand[v, u, 2] > stand[v, u, 0] + 40  # with the arms down the chest shows the shirt
    noisy = syn.render_rgb(front, pose, seed=3, noise=3.0)[0]
    diff = noisy.astype(int) - img
    assert 1.5 < diff.std() < 4.5 and abs(diff.mean()) < 0.5
    assert not np.array_equal(syn.render_background(front, seed=4)[0], plate)


# --- capture writer ---------------------------------------------------------------------------------------------------
def _files(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_write_capture_layout(tmp_path):
    out = syn.write_capture(tmp_path / "cap", motion="walk", frames=3, cameras=4, size=(200, 150), seed=5)
    names = ["01", "02", "03", "04"]
    files = _files(out)
    expected = {"intri.yml", "extri.yml", "gt/keypoints3d.json", "gt/meta.json"}
    for n in names:
        expected |= {f"mask/{n}/{f:06d}.png" for f in range(3)} | {f"images/{n}/{f:06d}.jpg" for f in range(3)}
        expected.add(f"background/{n}.png")
    assert set(files) == expected

    fmt, group = load_calibration(out)
    assert fmt == "easymocap" and group.names == names
    cams = syn.ring_cameras(4, size=(200, 150))
    for a, b in zip(group, cams):
        np.testing.assert_allclose(a.K, b.K)
        np.testing.assert_allclose(a.R, b.R, atol=1e-9)
        np.testing.assert_allclose(a.t, b.t, atol=1e-9)
        assert a.size == (200, 150)

    gt = json.loads((out / "gt" / "keypoints3d.json").read_text())
    assert gt["keypoints"] == list(syn.KEYPOINT_NAMES) and gt["units"] == "m" and gt["up"] == "+z" and gt["fps"] == 30.0
    assert [f["frame"] for f in gt["frames"]] == [0, 1, 2]
    kp = np.array([f["keypoints3d"] for f in gt["frames"]])
    assert kp.shape == (3, 18, 3)
    frames_read, kp_read, _ = kpmod.read_keypoints(out / "gt" / "keypoints3d.json")
    np.testing.assert_allclose(kp_read[..., :3], kp)
    meta = json.loads((out / "gt" / "meta.json").read_text())
    assert meta["generator"] == "hullpose.synthetic"
    assert (meta["motion"], meta["frames"], meta["cameras"], meta["size"], meta["seed"]) == ("walk", 3, 4, [200, 150], 5)
    # the walk is centred: it passes the origin half-way
    np.testing.assert_allclose(kp[1, IDX["pelvis"], :2], [0.0, 0.0], atol=1e-9)

    pose = syn.motion_pose("walk", 2, root=kp[0, IDX["pelvis"], :2])
    np.testing.assert_allclose(syn.pose_keypoints(pose), kp[2], atol=1e-6)
    for cam, m in zip(cams, syn.render_masks(cams, pose)):
        png = cv2.imread(str(out / "mask" / cam.name / "000002.png"), cv2.IMREAD_UNCHANGED)
        assert png.dtype == np.uint8 and png.shape == (150, 200) and set(np.unique(png)) == {0, 255}
        assert np.array_equal(png == 255, m)
        bgr = cv2.imread(str(out / "images" / cam.name / "000002.jpg"))
        assert bgr.shape == (150, 200, 3)
        u, v = np.rint(cam.project(kp[2, [IDX["chest"]]])[0]).astype(int)
        patch = bgr[v - 1 : v + 2, u - 1 : u + 2].reshape(-1, 3).mean(axis=0)
        if cam.name in ("01", "03"):  # front and side views see the blue shirt at the chest
            assert patch[0] > patch[2] + 40  # stored as BGR, so blue is channel 0 on disk
        plate = cv2.imread(str(out / "background" / f"{cam.name}.png"))
        assert plate.shape == (150, 200, 3)

    from hullpose.io.capture import open_capture

    cap = open_capture(out)
    assert cap.frames == [0, 1, 2] and cap.has_images and cap.has_backgrounds


def test_write_capture_is_deterministic(tmp_path):
    kw = dict(motion="squat", frames=2, cameras=3, size=(120, 90), noise=2.0)
    a = _files(syn.write_capture(tmp_path / "a", seed=11, **kw))
    b = _files(syn.write_capture(tmp_path / "b", seed=11, **kw))
    c = _files(syn.write_capture(tmp_path / "c", seed=12, **kw))
    assert a == b
    assert {k for k in a if a[k] != c[k]} >= {"background/01.png", "images/01/000000.jpg", "gt/meta.json"}
    assert all(a[k] == c[k] for k in a if k.startswith("mask/") or k.endswith(".yml") or k.endswith("keypoints3d.json"))


def test_write_capture_masks_only_and_view_check(tmp_path):
    out = syn.write_capture(tmp_path / "m", motion="stand", frames=1, cameras=2, size=(120, 90), rgb=False)
    assert not (out / "images").exists() and not (out / "background").exists()
    assert (out / "mask" / "02" / "000000.png").is_file()
    with pytest.raises(ValueError, match="leaves the view"):
        syn.write_capture(tmp_path / "x", motion="stand", frames=1, cameras=2, size=(120, 90), rgb=False, focal=300.0)
