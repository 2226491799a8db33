"""Voxel volumes and the frustum-intersection bounding box."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hullpose import synthetic as syn
from hullpose.io.cameras import Camera, CameraGroup
from hullpose.errors import ReconstructionError
from hullpose.hull.volume import Volume, bounding_box, grid_for_box, silhouette_rect

CENTRE = np.array([0.1, -0.05, 1.0])
RADIUS = 0.3


def _pixel_world(cams, depth: float) -> float:
    """World size of one pixel at ``depth`` in the coarsest camera."""
    return depth / min(c.K[0, 0] for c in cams)


# --- grid -----------------------------------------------------------------------------------------------
@settings(max_examples=80, deadline=None)
@given(
    lo=st.tuples(*[st.floats(-10, 10)] * 3),
    ext=st.tuples(*[st.floats(0.01, 5)] * 3),
    grid_height=st.integers(8, 300),
)
def test_grid_for_box(lo, ext, grid_height):
    lo, ext = np.array(lo), np.array(ext)
    hi = lo + ext
    origin, voxel, shape = grid_for_box(lo, hi, grid_height)
    assert isinstance(voxel, float) and voxel == pytest.approx(ext.max() / grid_height)  # isotropic
    assert shape[int(np.argmax(ext))] == grid_height  # grid_height voxels on the longest side
    shape = np.array(shape)
    assert np.all(shape >= 1)
    # the voxels' cells cover the box, overshooting by less than one voxel per axis, centred on it
    cell_lo = origin - voxel / 2
    cell_hi = origin + (shape - 0.5) * voxel
    tol = 1e-9 * (1 + np.abs(lo).max() + ext.max())
    assert np.all(cell_lo <= lo + tol) and np.all(cell_hi >= hi - tol)
    assert np.all((cell_hi - cell_lo) - ext < voxel + tol)
    np.testing.assert_allclose((cell_lo + cell_hi) / 2, (lo + hi) / 2, atol=tol)


def test_grid_for_box_known_answer():
    origin, voxel, shape = grid_for_box(np.zeros(3), np.array([1.0, 0.5, 2.0]), 20)
    assert voxel == pytest.approx(0.1) and shape == (10, 5, 20)
    np.testing.assert_allclose(origin, [0.05, 0.05, 0.05])
    with pytest.raises(ValueError, match="grid_height"):
        grid_for_box(np.zeros(3), np.ones(3), 4)


# --- Volume ---------------------------------------------------------------------------------------------
def test_volume_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    occ = rng.random((5, 7, 3)) > 0.6  # 105 voxels: not a multiple of 8 bits
    vol = Volume(occ, [0.1, -2.0, 3.5], 0.0125)
    vol.save(tmp_path / "v.npz")
    back = Volume.load(tmp_path / "v.npz")
    np.testing.assert_array_equal(back.occupancy, occ)
    assert back.occupancy.dtype == bool and back.shape == (5, 7, 3)
    np.testing.assert_array_equal(back.origin, vol.origin)
    assert back.voxel_size == vol.voxel_size
    assert back.count == occ.sum() and back.volume == pytest.approx(occ.sum() * 0.0125**3)


def test_volume_coordinates():
    occ = np.zeros((4, 5, 6), bool)
    occ[1, 2, 3] = True
    vol = Volume(occ, [1.0, 2.0, 3.0], 0.5)
    np.testing.assert_allclose(vol.to_world([[1, 2, 3]]), [[1.5, 3.0, 4.5]])
    np.testing.assert_allclose(vol.to_voxel(vol.to_world([[1.25, 2, 3]])), [[1.25, 2, 3]])
    np.testing.assert_allclose(vol.points(), [[1.5, 3.0, 4.5]])
    # contains: the voxel a point falls in (nearest centre), False outside the grid
    assert vol.contains(np.array([[1.5, 3.0, 4.5], [1.7, 2.8, 4.3], [1.8, 3.0, 4.5], [-5, 0, 0], [100, 100, 100]])).tolist() == [
        True,
        True,
        False,
        False,
        False,
    ]
    sk = vol.with_occupancy(np.zeros_like(occ), kind="skeleton")
    assert sk.meta["kind"] == "skeleton" and sk.count == 0
    np.testing.assert_array_equal(sk.origin, vol.origin)
    with pytest.raises(ValueError, match="3D"):
        Volume(np.zeros((3, 3), bool), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="voxel_size"):
        Volume(occ, np.zeros(3), 0.0)


def test_surface_mesh_of_a_sphere():
    origin, voxel, shape = grid_for_box(CENTRE - RADIUS - 0.02, CENTRE + RADIUS + 0.02, 64)
    pts = origin + np.indices(shape).reshape(3, -1).T * voxel
    occ = (np.linalg.norm(pts - CENTRE, axis=1) <= RADIUS).reshape(shape)
    vol = Volume(occ, origin, voxel)
    assert vol.volume == pytest.approx(4 / 3 * np.pi * RADIUS**3, rel=0.01)
    verts, faces = vol.surface_mesh()
    # vertices in world units, on the sphere to within a voxel
    assert np.abs(np.linalg.norm(verts - CENTRE, axis=1) - RADIUS).max() < voxel
    area = np.linalg.norm(np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]]), axis=1).sum() / 2
    # marching cubes on a binary staircase overestimates a sphere's area by ~8-9 % (measured 1.089 here)
    assert 1.0 < area / (4 * np.pi * RADIUS**2) < 1.12
    with pytest.raises(ReconstructionError, match="empty"):
        vol.with_occupancy(np.zeros_like(occ)).surface_mesh()


def test_surface_mesh_of_a_block_touching_the_grid_edge():
    occ = np.zeros((4, 4, 4), bool)
    occ[:2, :, :] = True  # touches the grid's faces: the padding closes the surface
    verts, faces = Volume(occ, np.zeros(3), 1.0).surface_mesh()
    assert verts.min(axis=0) == pytest.approx([-0.5, -0.5, -0.5], abs=1e-6)
    assert verts.max(axis=0) == pytest.approx([1.5, 3.5, 3.5], abs=1e-6)


# --- silhouette rectangles and the bounding box --------------------------------------------------------------
def test_silhouette_rect():
    m = np.zeros((10, 20), bool)
    assert silhouette_rect(m) is None
    m[2:5, 3:9] = True
    assert silhouette_rect(m) == (2.5, 1.5, 8.5, 4.5)  # outer edges of the boundary pixels


@pytest.mark.parametrize("elevation", [0.0, 20.0])
@pytest.mark.parametrize("phase", [0.0, 22.5, 10.0])
def test_box_of_a_sphere_from_an_8_camera_ring(orbit_cameras, sphere_masks, elevation, phase):
    cams = orbit_cameras([elevation], [8], phase_deg=phase)
    box = bounding_box(CameraGroup(cams), sphere_masks(cams, CENTRE, RADIUS))
    assert box.used == [c.name for c in cams] and box.notes == []
    # contains the sphere: exactly, up to the pixel sampling of the masks (the outermost on-pixel's centre
    # ray hits the sphere, which may go on for less than a pixel beyond it; the rectangle adds half of one)
    tol = _pixel_world(cams, 3.0 + RADIUS)
    assert np.all(box.lo <= CENTRE - RADIUS + tol) and np.all(box.hi >= CENTRE + RADIUS - tol)
    ratio = (box.hi - box.lo) / (2 * RADIUS)
    assert np.all(ratio <= 1.10)  # measured: 1.004-1.007 at elevation 0, up to 1.067 (z) at 20 degrees


@pytest.mark.parametrize("size", [(0.5, 0.5, 0.5), (0.55, 0.5, 1.8)], ids=["cube", "tall"])
@pytest.mark.parametrize("phase", [0.0, 22.5], ids=["aligned", "rotated"])
def test_box_of_a_box_from_an_8_camera_ring(orbit_cameras, box_masks, size, phase):
    """An axis-aligned box seen by a ring at its own height.

    The frustum box bounds the intersection of 16 planes tangent to the box's vertical edges. When cameras
    look along the box's axes some of those planes are the box's faces and the frustum box is tight
    (measured 1.055-1.071); when the ring is turned by 22.5 degrees no plane is parallel to a face and the
    polygon's corners stick out 34-37 % beyond the box (an inherent limit of rectangle frusta, not a bug):
    there only containment is asserted."""
    lo = np.array([-0.25, -0.2, 1.0]) - np.array([0.0, 0.0, size[2] / 2])
    hi = lo + np.array(size)
    cams = orbit_cameras([0.0], [8], distance=4.0, focal=250.0, phase_deg=phase)
    masks = box_masks(cams, lo, hi)
    assert not any(m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any() for m in masks)
    box = bounding_box(CameraGroup(cams), masks)
    assert box.notes == []
    tol = _pixel_world(cams, 4.5) / 2
    assert np.all(box.lo <= lo + tol) and np.all(box.hi >= hi - tol)
    ratio = (box.hi - box.lo) / (hi - lo)
    if phase == 0.0:
        assert np.all(ratio <= 1.10)
    else:
        assert np.all(ratio[:2] <= 1.45)  # measured 1.34-1.37: documents the looseness


@pytest.mark.parametrize("motion, frame", [("stand", 0), ("walk", 7), ("walk", 20), ("squat", 30)])
def test_box_of_the_generator_body(motion, frame):
    """Contains the body's true extent; how loose the box gets depends on the pose.

    The frustum intersection bounds the silhouettes' rectangles, not the silhouettes: measured over the
    built-in motions (8 ring cameras) the box is up to 14 % longer than the body (arms out in raise_arms)
    and up to 40 % along the walking direction when a walker is 1.7 m off the ring's centre, so the 10 %
    bound is only asserted here for the poses near the centre."""
    cams = syn.ring_cameras(8, size=(320, 240))
    pose = syn.motion_pose(motion, frame, 30.0)
    prims = syn.body_primitives(pose)
    lo = np.min([p.aabb()[0] for p in prims], axis=0)
    hi = np.max([p.aabb()[1] for p in prims], axis=0)
    box = bounding_box(CameraGroup(cams), syn.render_masks(cams, pose))
    tol = _pixel_world(cams, 4.5) / 2  # the half pixel of mask sampling, at the body's farthest depth
    assert np.all(box.lo <= lo + tol) and np.all(box.hi >= hi - tol)
    assert np.all((box.hi - box.lo) / (hi - lo) <= 1.11)  # measured max over these four: 1.102


def test_margin():
    cams = syn.ring_cameras(4, size=(160, 120))
    masks = syn.render_masks(cams, None)
    a = bounding_box(CameraGroup(cams), masks)
    b = bounding_box(CameraGroup(cams), masks, margin=0.05)
    np.testing.assert_allclose(b.lo, a.lo - 0.05)
    np.testing.assert_allclose(b.hi, a.hi + 0.05)


def test_empty_silhouette_is_noted_and_skipped(orbit_cameras, sphere_masks):
    cams = orbit_cameras([10.0], [8])
    masks = sphere_masks(cams, CENTRE, RADIUS)
    full = bounding_box(CameraGroup(cams), masks)
    masks[3] = np.zeros_like(masks[3])
    box = bounding_box(CameraGroup(cams), masks)
    assert cams[3].name not in box.used and len(box.used) == 7
    assert box.notes == [f"camera {cams[3].name}: empty silhouette, not used for the bounding box"]
    # one camera less can only loosen the box, and it still holds the sphere
    assert np.all(box.lo <= full.lo + 1e-9) and np.all(box.hi >= full.hi - 1e-9)
    tol = _pixel_world(cams, 3.3)
    assert np.all(box.lo <= CENTRE - RADIUS + tol) and np.all(box.hi >= CENTRE + RADIUS - tol)


def test_silhouette_touching_the_border_is_noted_and_not_a_bound(orbit_cameras, sphere_masks):
    cams = orbit_cameras([10.0], [8])
    # camera 0 looks off to the side: the sphere is cut by the left border of its image
    c0 = cams[0]
    K = c0.K.copy()
    K[0, 2] -= 150.0
    cams[0] = Camera(c0.name, K, None, c0.R, c0.t, c0.size)
    masks = sphere_masks(cams, CENTRE, RADIUS)
    assert masks[0][:, 0].any() and not masks[0][:, -1].any()
    box = bounding_box(CameraGroup(cams), masks)
    assert any(n.startswith(f"camera {c0.name}: silhouette touches the image border (left)") for n in box.notes)
    assert len(box.used) == 8
    tol = _pixel_world(cams, 3.3)
    assert np.all(box.lo <= CENTRE - RADIUS + tol) and np.all(box.hi >= CENTRE + RADIUS - tol)


def test_disjoint_frusta_raise(orbit_cameras, sphere_masks):
    cams = orbit_cameras([10.0], [8])
    masks = sphere_masks(cams, CENTRE, RADIUS)
    # move every other camera 5 m sideways (its silhouette unchanged): the frusta no longer meet
    shifted = []
    for i, c in enumerate(cams):
        if i % 2:
            c = Camera(c.name, c.K, None, c.R, c.t - c.R @ np.array([5.0, 0.0, 0.0]), c.size)
        shifted.append(c)
    with pytest.raises(ReconstructionError, match="do not intersect"):
        bounding_box(CameraGroup(shifted), masks)


def test_too_few_cameras_raise(orbit_cameras, sphere_masks):
    cams = orbit_cameras([0.0], [4])
    masks = sphere_masks(cams, CENTRE, RADIUS)
    masks = [masks[0]] + [np.zeros_like(m) for m in masks[1:]]
    with pytest.raises(ReconstructionError, match="at least 2"):
        bounding_box(CameraGroup(cams), masks)


def test_parallel_cameras_give_an_unbounded_region_error(sphere_masks):
    from hullpose.io.cameras import look_at

    cams = []
    for i, x in enumerate((-0.05, 0.05)):  # side by side, looking the same way
        R, t = look_at(np.array([x, -3.0, 1.0]), np.array([x, 0.0, 1.0]))
        cams.append(Camera(f"p{i}", [[600, 0, 159.5], [0, 600, 119.5], [0, 0, 1]], None, R, t, (320, 240)))
    with pytest.raises(ReconstructionError, match="unbounded"):
        bounding_box(CameraGroup(cams), sphere_masks(cams, CENTRE, RADIUS))
