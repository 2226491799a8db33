"""Silhouettes with a confidence: the three-level subtraction and the hull that only confident background carves."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.hull.carving import carve, carve_fused, visual_hull
from hullpose.hull.silhouettes import hysteresis_silhouette, subtract_background, subtract_confident
from hullpose.hull.volume import Volume, bounding_box, grid_for_box
from hullpose.io.cameras import CameraGroup


def _grid(group, masks, n=80):
    box = bounding_box(group, masks)
    return grid_for_box(box.lo - 0.05, box.hi + 0.05, n)


def test_fused_carving_is_the_per_voxel_rule(body_scene):
    """Kept = inside every loose mask and inside all but ``tolerance`` strict ones, voxel by voxel."""
    group, _, masks, _ = body_scene
    origin, voxel, shape = _grid(group, masks)
    rng = np.random.default_rng(0)
    strict = [m & (rng.random(m.shape) > 0.02) for m in masks]  # speckled misses
    strict[3] = np.zeros_like(masks[3])  # one camera sees nothing confidently
    loose = [m | s for m, s in zip(masks, strict)]
    loose[5] = masks[5].copy()
    loose[5][: masks[5].shape[0] // 3] = False  # one camera confidently sees background on the top third
    for tol in (0, 1, 2):
        got = carve_fused(group, strict, loose, origin, voxel, shape, tolerance=tol)
        in_loose = np.stack([carve(group, [lm if i == c else np.ones_like(lm) for i, lm in enumerate(loose)], origin, voxel, shape, min_views=len(group)) for c in range(len(group))])
        in_strict = np.stack([carve(group, [sm if i == c else np.ones_like(sm) for i, sm in enumerate(strict)], origin, voxel, shape, min_views=len(group)) for c in range(len(group))])
        ref = in_loose.all(axis=0) & ((~in_strict).sum(axis=0) <= tol)
        assert np.array_equal(got, ref), f"tolerance {tol}: {(got != ref).sum()} voxels differ"
    assert not carve_fused(group, strict, loose, origin, voxel, shape, tolerance=0).any()  # camera 3 carves all


def test_unsure_camera_is_outvoted_but_confident_background_carves(body_scene):
    group, _, masks, keypoints = body_scene
    exact = visual_hull(group, masks, grid_height=96)
    strict = list(masks)
    strict[2] = np.zeros_like(masks[2])
    strict[2][masks[2].shape[0] // 2 :] = masks[2][masks[2].shape[0] // 2 :]  # the top half missed (unsure)
    hard = visual_hull(group, strict, grid_height=96)
    fused = visual_hull(group, strict, grid_height=96, loose=masks, tolerance=1)
    assert not hard.contains(keypoints[:1]).any()  # the hard hull loses the head
    assert fused.contains(keypoints).all()
    assert abs(fused.volume - exact.volume) < 0.05 * exact.volume
    with pytest.raises(ValueError, match="tolerance"):
        carve_fused(group, masks, masks, exact.origin, exact.voxel_size, exact.shape, tolerance=len(group) - 1)


@pytest.fixture(scope="module")
def rgb_scene():
    cams = syn.ring_cameras(4, size=(640, 480))[:2]
    pose = syn.motion_pose("walk", 10, 30.0)
    return syn.render_rgb(cams, pose, seed=3, noise=2.0), syn.render_background(cams, seed=3, noise=2.0), syn.render_masks(cams, pose)


def test_confident_subtraction_strict_is_the_plain_one_and_loose_holds_it(rgb_scene):
    for img, plate, mask in zip(*rgb_scene):
        strict, loose = subtract_confident(img, plate)
        np.testing.assert_array_equal(strict, subtract_background(img, plate))
        assert (loose >= strict).all()
        assert (mask & ~loose).sum() <= (mask & ~strict).sum()
        assert loose.sum() <= 1.5 * mask.sum()  # noise and far shadows stay background


def test_a_person_the_colour_of_the_wall_is_unsure_not_background(rgb_scene):
    """Paint part of the person in the plate's own colour, a little darker (as a shadow would be): the strict
    silhouette loses it, the loose one keeps it (it changed by more than the noise)."""
    img, plate, mask = (x[0] for x in rgb_scene)
    img = img.copy()
    rows = np.flatnonzero(mask.any(axis=1))
    part = mask.copy()
    part[rows[0] + len(rows) // 6 :] = False  # the head
    img[part] = (plate[part] * 0.85).astype(np.uint8)
    strict, loose = subtract_confident(img, plate)
    assert strict[part].mean() < 0.2
    assert loose[part].mean() > 0.8


def test_hysteresis_keeps_only_regions_touching_the_strict_silhouette():
    weak = np.zeros((50, 80), bool)
    weak[10:30, 10:30] = True
    weak[10:30, 50:70] = True  # far away: no strict pixel in it
    weak[40, 40] = True  # a lone noise pixel
    strict = np.zeros_like(weak)
    strict[15:20, 15:20] = True
    got = hysteresis_silhouette(weak, strict)
    assert got[11:29, 11:29].all() and not got[:, 45:].any() and not got[40, 40]


def test_three_level_hull_is_the_two_silhouette_hull(body_scene):
    """visual_hull with ``loose`` (closed on the rectangles, one 3-level mask per camera) keeps exactly the
    voxels of carve_fused on the closed full-size strict and loose masks, carved as 2C silhouettes."""
    from hullpose.hull.carving import _carve_weighted
    from hullpose.hull.silhouettes import close_gaps, close_gaps_crop

    group, _, masks, _ = body_scene
    rng = np.random.default_rng(1)
    strict = [m & (rng.random(m.shape) > 0.05) for m in masks]
    loose = [m | np.roll(m, 3, axis=1) for m in masks]
    strict[1] = strict[1].copy()
    strict[1][: masks[1].shape[0] // 2] = False  # the top half unsure
    hull = visual_hull(group, strict, grid_height=72, loose=loose, tolerance=1)
    r = 2
    for m in (strict[0], loose[0]):
        crop, (x, y, w, h) = close_gaps_crop(m, r)
        full = close_gaps(m, r)
        assert np.array_equal(full[y : y + h, x : x + w], crop.view(bool)) and full.sum() == crop.sum()
    C = len(group)
    closed_s = [close_gaps(m, 1) for m in strict]
    closed_l = [close_gaps(m, 1) for m in loose]
    for tol in (0, 1, 2):
        weight = np.concatenate([np.ones(C, np.int64), np.full(C, tol + 1, np.int64)])
        two = _carve_weighted(list(group) * 2, closed_s + closed_l, hull.origin, hull.voxel_size, hull.shape, tol, weight, np.full(2 * C, -1, np.int64), False, 16, 2)
        got = carve_fused(group, closed_s, closed_l, hull.origin, hull.voxel_size, hull.shape, tolerance=tol)
        assert two.any() and np.array_equal(got, two), f"tolerance {tol}: {(got != two).sum()} voxels differ"
