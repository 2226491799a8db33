"""Shape-from-silhouette carving: exact volumes of a carved sphere, the generator's body, the box kernel against
per-voxel carving (and the bounds it relies on), min_views, conservative carving, lens distortion, and errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hullpose.hull import carving
from hullpose import synthetic as syn
from hullpose.io.cameras import Camera, CameraGroup, look_at
from hullpose.hull.carving import carve, visual_hull
from hullpose.errors import ReconstructionError
from hullpose.hull.volume import bounding_box, grid_for_box

CENTRE = np.array([0.1, -0.05, 1.0])
RADIUS = 0.3
SPHERE_VOLUME = 4 / 3 * np.pi * RADIUS**3


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def _voxel_centres(vol) -> np.ndarray:
    return vol.to_world(np.indices(vol.shape).reshape(3, -1).T)


# --- a sphere: known volumes ---------------------------------------------------------------------------------
def test_sphere_from_16_cameras_carves_to_the_sphere_volume(orbit_cameras, sphere_masks, sphere_hull_fraction):
    """8 cameras on the equator plus 4 at +40 and 4 at -40 degrees: the visual hull of a ball from these
    views is only 0.8 % larger than the ball (exact cone intersection), so the carved volume must match the
    ball's to 3 %. Measured: 1.0025 at grid heights 64-128."""
    cams = orbit_cameras([0.0, 40.0, -40.0], [8, 4, 4])
    vol = visual_hull(CameraGroup(cams), sphere_masks(cams, CENTRE, RADIUS), grid_height=96)
    assert vol.volume == pytest.approx(SPHERE_VOLUME, rel=0.03)
    exact = sphere_hull_fraction(cams, CENTRE, RADIUS, _voxel_centres(vol)).reshape(vol.shape)
    assert exact.sum() * vol.voxel_size**3 == pytest.approx(SPHERE_VOLUME * 1.008, rel=0.002)
    assert vol.count == pytest.approx(exact.sum(), rel=0.03)
    assert _iou(vol.occupancy, exact) > 0.97


def test_sphere_from_an_8_camera_ring_carves_to_its_exact_hull(orbit_cameras, sphere_masks, sphere_hull_fraction):
    """An equatorial ring of 8 sees a ball's visual hull 2.1 % larger than the ball (the intersection of the
    8 tangent cones, evaluated exactly on the voxel centres). The carved volume is compared with that exact
    hull volume (3 %), not with the ball's; measured: carved 1.019, exact 1.021 times the ball."""
    cams = orbit_cameras([0.0], [8])
    vol = visual_hull(CameraGroup(cams), sphere_masks(cams, CENTRE, RADIUS), grid_height=96)
    pts = _voxel_centres(vol)
    exact = sphere_hull_fraction(cams, CENTRE, RADIUS, pts).reshape(vol.shape)
    assert vol.count == pytest.approx(exact.sum(), rel=0.03)
    assert exact.sum() * vol.voxel_size**3 / SPHERE_VOLUME == pytest.approx(1.021, abs=0.005)
    # a hull contains its object: every voxel centre a pixel inside the ball is kept
    px = 3.3 / cams[0].K[0, 0]
    deep = np.linalg.norm(pts - CENTRE, axis=1) <= RADIUS - px
    assert vol.occupancy.ravel()[deep].all()
    # and nothing a pixel outside the exact hull survives
    grown = sphere_hull_fraction(cams, CENTRE, RADIUS + px, pts)
    assert not (vol.occupancy.ravel() & ~grown).any()


def test_visual_hull_grid_and_meta(orbit_cameras, sphere_masks):
    cams = orbit_cameras([0.0], [8])
    masks = sphere_masks(cams, CENTRE, RADIUS)
    vol = visual_hull(CameraGroup(cams), masks, grid_height=40, margin_voxels=2)
    assert max(vol.shape) == 44  # grid_height plus the margin on both sides
    assert vol.meta["cameras_used"] == [c.name for c in cams] and vol.meta["box_notes"] == []
    box = bounding_box(CameraGroup(cams), masks)
    assert vol.voxel_size == pytest.approx((box.hi - box.lo).max() / 40, rel=1e-9)
    # the margin is empty: the hull lies inside the frustum box
    assert not vol.occupancy[[0, -1]].any() and not vol.occupancy[:, [0, -1]].any()


# --- the generator's body -------------------------------------------------------------------------------------------
def test_body_hull_contains_every_keypoint_and_the_body(body_scene):
    group, pose, masks, keypoints = body_scene
    vol = visual_hull(group, masks, grid_height=128)
    assert vol.contains(keypoints).all()
    # every voxel centre at least one pixel deep inside the body is kept
    pts = _voxel_centres(vol)
    depth = 4.5 / group[0].K[0, 0]
    inside = syn.body_contains(pose, pts, margin=-depth)
    assert inside.sum() > 1000
    assert vol.occupancy.ravel()[inside].all()
    # and the hull is not absurdly fat: the body is a sizeable share of it
    body = syn.body_contains(pose, pts)
    assert 0.4 < body.sum() / vol.count <= 1.0


# --- the block kernel is exact -----------------------------------------------------------------------------------------
def _wild_rig(seed: int):
    """5 close, wide-angle cameras (f 60-120 px for 320x240; half the rigs with strong random distortion) around
    a 64^3 grid, with random blobby masks: voxel footprints reach far off-axis and off the images, where a
    block's projected footprint is hardest to bound."""
    rng = np.random.default_rng(seed)
    cams, masks = [], []
    for i in range(5):
        a = 2 * np.pi * i / 5 + rng.uniform(0, 1)
        R, t = look_at(np.array([1.3 * np.cos(a), 1.3 * np.sin(a), rng.uniform(-1, 1)]), rng.uniform(-0.3, 0.3, 3))
        f = rng.uniform(60, 120)
        K = np.array([[f, 0, 160], [0, f * rng.uniform(0.8, 1.2), 120], [0, 0, 1.0]])
        dist = None
        if seed % 2:
            dist = [rng.uniform(-0.2, 0.3), rng.uniform(-0.05, 0.05), rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), 0]
        cams.append(Camera(f"{i}", K, dist, R, t, (320, 240)))
        masks.append(cv2.GaussianBlur(rng.random((240, 320)), (0, 0), 6) > 0.5)
    return CameraGroup(cams), masks, np.full(3, -0.8), 1.6 / 64, (64, 64, 64)


#: (block, leaf): the default (16, 2), testing down to 2^3 boxes, not testing 4^3 ones, odd and clipped edges
BOX_SETTINGS = [(16, 2), (2, 1), (4, 1), (8, 2), (16, 1), (16, 4), (32, 2), (3, 1), (5, 2)]


@pytest.mark.parametrize("seed", range(12))
def test_block_kernel_equals_per_voxel_carving_on_wild_rigs(seed):
    group, masks, origin, voxel, shape = _wild_rig(seed)
    for min_views in (5, 4):
        for conservative in (False, True):
            ref = carve(group, masks, origin, voxel, shape, block=1, min_views=min_views, conservative=conservative)
            assert ref.any()
            for block, leaf in BOX_SETTINGS:
                got = carve(group, masks, origin, voxel, shape, block=block, leaf=leaf, min_views=min_views, conservative=conservative)
                assert np.array_equal(got, ref), (
                    f"block={block} leaf={leaf} min_views={min_views} conservative={conservative}: {(got != ref).sum()} voxels differ"
                )


@pytest.mark.parametrize("distortion", [None, -0.22])
def test_block_kernel_equals_per_voxel_carving_on_the_body(distortion):
    cams = syn.ring_cameras(8, size=(320, 240), distortion=distortion)
    masks = syn.render_masks(cams, syn.motion_pose("walk", 3, 30.0))
    group = CameraGroup(cams)
    box = bounding_box(group, masks)
    origin, voxel, shape = grid_for_box(box.lo - 0.05, box.hi + 0.05, 96)
    for conservative in (False, True):
        ref = carve(group, masks, origin, voxel, shape, block=1, conservative=conservative)
        for block, leaf in ((16, 2), (3, 1), (8, 1)):
            assert np.array_equal(carve(group, masks, origin, voxel, shape, block=block, leaf=leaf, conservative=conservative), ref)


@pytest.mark.parametrize("seed", [1, 3, 5, 7])
def test_box_bounds_hold_every_centre_pixel(seed):
    """The box test's bound (corners, and with distortion a Taylor expansion with tabulated curvature) holds
    the exact pixel of every voxel centre of random boxes of the strongly distorted wild rigs."""
    group, masks, origin, voxel, shape = _wild_rig(seed)
    tx, ty, tz = carving._axis_tables(group, origin, voxel, shape)
    intr = np.array([[c.K[0, 0], c.K[0, 1], c.K[0, 2], c.K[1, 1], c.K[1, 2]] for c in group])
    dist = np.array([c.dist for c in group])
    kinds = carving._distortion_kinds(group)
    r_safe = np.array([carving._monotonic_radius(tuple(c.dist)) if c.has_distortion else np.inf for c in group])
    curv, dr = carving._curvature_tables(intr, dist, kinds, r_safe)
    z_floor = carving._depth_floors(tx, ty, tz)
    rng = np.random.default_rng(seed)
    bounded = 0
    for _ in range(400):
        c = int(rng.integers(len(group)))
        e = rng.integers(1, 17, 3)
        lo = rng.integers(0, np.array(shape) - e + 1)
        hi = lo + e - 1
        ulo, uhi, vlo, vhi, _, ok = carving._box_bounds(
            tx, ty, tz, z_floor, c, lo[0], hi[0], lo[1], hi[1], lo[2], hi[2], intr, dist, kinds, r_safe, curv, dr
        )
        if not ok:
            continue
        bounded += 1
        idx = np.stack(np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 3)
        px = group[c].project(origin + idx * voxel)
        assert (px[:, 0] >= ulo - 1e-6).all() and (px[:, 0] <= uhi + 1e-6).all()
        assert (px[:, 1] >= vlo - 1e-6).all() and (px[:, 1] <= vhi + 1e-6).all()
    assert bounded > 100


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_grid_windows_cut_nothing_a_voxel_reads(seed, monkeypatch):
    """The masks are cropped inside the grid's footprint in each image; with whole-image windows (the crops
    of the silhouettes' bounding rectangles alone) the carving is the same, centre and conservative."""
    group, masks, origin, voxel, shape = _wild_rig(seed)
    origin = origin + 0.3  # the grid partly off some images and close to some cameras
    got = [carve(group, masks, origin, voxel, shape, conservative=cons) for cons in (False, True)]

    def whole_images(tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, sizes, radius):
        return np.column_stack([np.zeros((len(sizes), 2), np.int64), sizes - 1])

    monkeypatch.setattr(carving, "_grid_windows", whole_images)
    for cons, g in zip((False, True), got):
        np.testing.assert_array_equal(g, carve(group, masks, origin, voxel, shape, conservative=cons))


def test_radial_only_distortion_shortcut_is_exact(monkeypatch):
    """Cameras with only k1 k2 k3 skip the rational denominator and the tangential terms: bit for bit the
    same pixels (so the same carving) as the full model."""
    cams = syn.ring_cameras(8, size=(320, 240), distortion=-0.22)
    group = CameraGroup(cams)
    masks = syn.render_masks(cams, syn.motion_pose("walk", 3, 30.0))
    box = bounding_box(group, masks)
    origin, voxel, shape = grid_for_box(box.lo - 0.05, box.hi + 0.05, 96)
    assert (carving._distortion_kinds(group) == 1).all()
    fast = [carve(group, masks, origin, voxel, shape, block=b) for b in (1, 16)]
    monkeypatch.setattr(carving, "_distortion_kinds", lambda cams: np.full(len(cams), 2, np.int64))
    for b, f in zip((1, 16), fast):
        np.testing.assert_array_equal(f, carve(group, masks, origin, voxel, shape, block=b))


# --- min_views ------------------------------------------------------------------------------------------------------------
def test_min_views_survives_an_emptied_silhouette(body_scene):
    group, pose, masks, keypoints = body_scene
    box = bounding_box(group, masks)
    origin, voxel, shape = grid_for_box(box.lo, box.hi, 96)
    good = carve(group, masks, origin, voxel, shape)
    bad = list(masks)
    bad[2] = np.zeros_like(bad[2])
    assert not carve(group, bad, origin, voxel, shape).any()  # all views required: the empty mask carves everything
    got = carve(group, bad, origin, voxel, shape, min_views=len(group) - 1)
    # exactly the hull of the other seven cameras (the grid is inside every view)
    others = CameraGroup([c for i, c in enumerate(group) if i != 2])
    np.testing.assert_array_equal(got, carve(others, [m for i, m in enumerate(masks) if i != 2], origin, voxel, shape))
    assert (got >= good).all()
    from hullpose.hull.volume import Volume

    assert Volume(got, origin, voxel).contains(keypoints).all()


def test_min_views_survives_a_holed_silhouette(body_scene):
    group, pose, masks, keypoints = body_scene
    box = bounding_box(group, masks)
    origin, voxel, shape = grid_for_box(box.lo, box.hi, 96)
    from hullpose.hull.volume import Volume

    # punch a hole through camera 0's silhouette around the projected pelvis and chest
    bad = [m.copy() for m in masks]
    for k in (2, 3):  # chest, pelvis
        u, v = np.rint(group[0].project(keypoints[k : k + 1])[0]).astype(int)
        cv2.circle(bad[0].view(np.uint8), (int(u), int(v)), 6, 0, -1)
    strict = Volume(carve(group, bad, origin, voxel, shape), origin, voxel)
    assert not strict.contains(keypoints[2:4]).any()  # the hole tunnels through the hull
    tolerant = Volume(carve(group, bad, origin, voxel, shape, min_views=len(group) - 1), origin, voxel)
    assert tolerant.contains(keypoints).all()
    assert (tolerant.occupancy >= carve(group, masks, origin, voxel, shape)).all()


def test_min_views_is_monotonic(body_scene):
    group, _, masks, _ = body_scene
    box = bounding_box(group, masks)
    origin, voxel, shape = grid_for_box(box.lo, box.hi, 64)
    counts = [carve(group, masks, origin, voxel, shape, min_views=k).sum() for k in range(len(group), 1, -1)]
    assert counts == sorted(counts)


# --- conservative carving ---------------------------------------------------------------------------------------------
def test_conservative_is_a_superset_on_the_body(body_scene):
    group, _, masks, keypoints = body_scene
    box = bounding_box(group, masks)
    origin, voxel, shape = grid_for_box(box.lo, box.hi, 96)
    centre = carve(group, masks, origin, voxel, shape)
    cons = carve(group, masks, origin, voxel, shape, conservative=True)
    assert (cons >= centre).all()
    assert cons.sum() > centre.sum()  # it does keep more: the footprints' boundary voxels
    assert cons.sum() < 2.5 * centre.sum()


@pytest.mark.parametrize("seed", range(12))
def test_conservative_is_a_superset_on_wild_rigs(seed):
    """Voxels whose footprint straddles an image border are not carved by that camera (as their centre is not)."""
    group, masks, origin, voxel, shape = _wild_rig(seed)
    for min_views in (5, 4, 3):
        centre = carve(group, masks, origin, voxel, shape, min_views=min_views)
        cons = carve(group, masks, origin, voxel, shape, min_views=min_views, conservative=True)
        assert not (centre & ~cons).any(), f"min_views={min_views}: {(centre & ~cons).sum()} centre voxels lost"


# --- lens distortion -------------------------------------------------------------------------------------------------------
def test_distorted_ring_carves_the_same_sphere(orbit_cameras, sphere_masks):
    """A ball off the cameras' common target (so it images 10-20 degrees off-axis), 16 cameras, strong barrel
    distortion plus tangential terms. Measured: volume within 0.1 %, IoU 0.983 with the undistorted rig's
    hull; carving the same masks while ignoring the distortion gives volume -5.9 % and IoU 0.941."""
    r = 0.25
    centre = np.array([0.4, -0.3, 1.3])
    origin, voxel, shape = grid_for_box(centre - r - 0.05, centre + r + 0.05, 96)
    plain = orbit_cameras([0.0, 40.0, -40.0], [8, 4, 4], focal=400.0)
    dist = [-0.3, 0.08, 0.002, -0.001, 0.0]
    bent = orbit_cameras([0.0, 40.0, -40.0], [8, 4, 4], focal=400.0, dist=dist)
    ref = carve(CameraGroup(plain), sphere_masks(plain, centre, r), origin, voxel, shape)
    masks = sphere_masks(bent, centre, r)
    assert sum(np.logical_xor(a, b).sum() for a, b in zip(masks, sphere_masks(plain, centre, r))) > 1000  # it does bend
    got = carve(CameraGroup(bent), masks, origin, voxel, shape)
    assert got.sum() == pytest.approx(ref.sum(), rel=0.02)
    assert _iou(got, ref) >= 0.97
    ignored = carve(CameraGroup(plain), masks, origin, voxel, shape)
    assert _iou(ignored, ref) < 0.96 and abs(ignored.sum() / ref.sum() - 1) > 0.04


@pytest.mark.parametrize("k1", [-0.25, 0.25])
def test_distorted_ring_carves_the_same_body(k1):
    """The generator renders distorted masks with its own undistortion; the carved body agrees with the
    undistorted rig's (same focal length) on a common grid. Measured: volume within 0.4 %, IoU 0.966-0.969."""
    pose = syn.motion_pose("walk", 7, 30.0)
    focal = syn.ring_cameras(8, size=(320, 240))[0].K[0, 0]
    prims = syn.body_primitives(pose)
    lo = np.min([p.aabb()[0] for p in prims], axis=0) - 0.1
    hi = np.max([p.aabb()[1] for p in prims], axis=0) + 0.1
    origin, voxel, shape = grid_for_box(lo, hi, 128)
    occ = {}
    for d in (None, k1):
        cams = syn.ring_cameras(8, size=(320, 240), focal=focal, distortion=d)
        occ[d] = carve(CameraGroup(cams), syn.render_masks(cams, pose), origin, voxel, shape)
    assert occ[k1].sum() == pytest.approx(occ[None].sum(), rel=0.02)
    assert _iou(occ[k1], occ[None]) >= 0.95
    from hullpose.hull.volume import Volume

    assert Volume(occ[k1], origin, voxel).contains(syn.pose_keypoints(pose)).all()


# --- unseen is not carved, errors ---------------------------------------------------------------------------------------
def test_a_camera_that_does_not_see_the_grid_carves_nothing(orbit_cameras, sphere_masks):
    cams = orbit_cameras([0.0], [8])
    masks = sphere_masks(cams, CENTRE, RADIUS)
    origin, voxel, shape = grid_for_box(CENTRE - 0.35, CENTRE + 0.35, 48)
    ref = carve(CameraGroup(cams), masks, origin, voxel, shape)
    # a ninth camera looking away from the sphere, and a tenth with the sphere behind it: empty masks
    R, t = look_at(np.array([0.0, 0.0, 1.0]) + [0.0, 5.0, 0.0], np.array([0.0, 10.0, 1.0]))
    away = Camera("away", cams[0].K, None, R, t, cams[0].size)
    R, t = look_at(CENTRE + [0.0, 0.0, 0.5], CENTRE + [0.0, 0.0, 5.0])
    above = Camera("above", cams[0].K, None, R, t, cams[0].size)
    extra = CameraGroup(cams + [away, above])
    blank = np.zeros_like(masks[0])
    np.testing.assert_array_equal(carve(extra, masks + [blank, blank], origin, voxel, shape), ref)


def test_a_single_view_does_not_make_a_hull(orbit_cameras, sphere_masks):
    cams = orbit_cameras([0.0], [2])
    cams[1] = Camera(cams[1].name, cams[1].K, None, cams[1].R, cams[1].t - [0.0, 0.0, 50.0], cams[1].size)  # far behind
    masks = sphere_masks(cams, CENTRE, RADIUS)
    origin, voxel, shape = grid_for_box(CENTRE - 0.35, CENTRE + 0.35, 32)
    # camera 1 now sees nothing of the grid (it is behind it): one view is not enough for a voxel
    assert not carve(CameraGroup(cams), masks, origin, voxel, shape, min_views=1).any()


def test_empty_hull_raises(orbit_cameras):
    """Rectangles whose frusta meet, but silhouettes that agree on no voxel."""
    cams = orbit_cameras([0.0], [4], focal=300.0)
    masks = []
    for i in range(4):
        m = np.zeros((240, 320), bool)
        if i % 2 == 0:  # blobs high and low in the image
            m[40:46, 100:106] = True
            m[194:200, 214:220] = True
        else:  # blobs at mid height, left and right
            m[117:123, 100:106] = True
            m[117:123, 214:220] = True
        masks.append(m)
    with pytest.raises(ReconstructionError, match="visual hull is empty"):
        visual_hull(CameraGroup(cams), masks, grid_height=32)


def test_carve_validates_its_arguments(orbit_cameras, sphere_masks):
    cams = orbit_cameras([0.0], [4])
    masks = sphere_masks(cams, CENTRE, RADIUS)
    group = CameraGroup(cams)
    with pytest.raises(ValueError, match="one mask per camera"):
        carve(group, masks[:3], CENTRE, 0.01, (4, 4, 4))
    for bad in (0, 5):
        with pytest.raises(ValueError, match="min_views"):
            carve(group, masks, CENTRE, 0.01, (4, 4, 4), min_views=bad)


def test_carve_does_not_modify_the_masks(orbit_cameras, sphere_masks):
    cams = orbit_cameras([0.0], [4])
    masks = sphere_masks(cams, CENTRE, RADIUS)
    copies = [m.copy() for m in masks]
    carve(CameraGroup(cams), masks, CENTRE - 0.3, 0.02, (31, 31, 31), conservative=True)
    for m, c in zip(masks, copies):
        np.testing.assert_array_equal(m, c)


def test_visual_hull_does_not_reclose_masks_closed_wider(body_scene):
    """``closed_px``: a mask closed with a disk at least as wide as the hull's own closing is carved as it is
    (closing it again changes next to nothing: digital disks are not exactly nested); narrower ones are
    still closed."""
    from hullpose.hull.silhouettes import close_gaps

    group, _, masks, _ = body_scene
    cracked = [m.copy() for m in masks]
    for m in cracked:  # a one-pixel vertical crack through each silhouette
        ys, xs = np.nonzero(m)
        m[:, int(np.median(xs))] = False
    pre = [close_gaps(m, 6) for m in cracked]
    reference = visual_hull(group, pre, grid_height=64)
    skipped = visual_hull(group, pre, grid_height=64, closed_px=[6] * len(pre))
    assert np.count_nonzero(skipped.occupancy != reference.occupancy) < 0.01 * reference.occupancy.sum()
    # told the cracked masks were closed (wrongly), the hull is cut; told they were not, it is whole
    cut = visual_hull(group, cracked, grid_height=64, closed_px=[99] * len(cracked))
    whole = visual_hull(group, cracked, grid_height=64, closed_px=[0] * len(cracked))
    np.testing.assert_array_equal(whole.occupancy, visual_hull(group, cracked, grid_height=64).occupancy)
    assert cut.occupancy.sum() < whole.occupancy.sum()


def test_visual_hull_with_known_rectangles_equals_without(body_scene):
    from hullpose.hull.silhouettes import bounding_rect

    group, _, masks, _ = body_scene
    rects = [bounding_rect(m) for m in masks]
    a = visual_hull(group, masks, grid_height=64)
    b = visual_hull(group, masks, grid_height=64, rects=rects)
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    np.testing.assert_array_equal(a.origin, b.origin)
    # the rectangles are used, not recomputed: wrong ones give another box
    shifted = [(x + 20, y, w, h) for x, y, w, h in rects]
    assert not np.array_equal(visual_hull(group, masks, grid_height=64, rects=shifted).origin, a.origin)
