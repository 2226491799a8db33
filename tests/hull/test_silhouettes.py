"""Silhouettes: background subtraction on the generator's RGB and clean plates, cast shadows, gain changes,
given-mask binarisation and morphological cleaning."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.hull.silhouettes import SubtractionParams, _label_areas, binarize_mask, clean_silhouette, iou, subtract_background

SIZE = (640, 480)  # at 320x240 a limb is a few pixels wide and the 1 px boundary erosion alone costs ~10 IoU points


@pytest.fixture(scope="module")
def rgb_scene():
    """Two ring cameras (front and side) of a walking pose: RGB with sensor noise, clean plates, exact masks."""
    cams = syn.ring_cameras(4, size=SIZE)[:2]
    pose = syn.motion_pose("walk", 10, 30.0)
    images = syn.render_rgb(cams, pose, seed=3, noise=2.0)
    plates = syn.render_background(cams, seed=3, noise=2.0)
    masks = syn.render_masks(cams, pose)
    return images, plates, masks


def test_subtraction_matches_the_generator_masks(rgb_scene):
    for img, plate, mask in zip(*rgb_scene):
        fg = subtract_background(img, plate)
        assert fg.dtype == bool and fg.shape == mask.shape
        assert iou(fg, mask) >= 0.9


def test_subtraction_without_boundary_erosion_is_nearly_exact(rgb_scene):
    """The generator's RGB has no mixed (anti-aliased) boundary pixels, so the 1 px boundary erosion meant
    for real footage only removes true silhouette pixels; without it the subtraction is almost exact."""
    params = SubtractionParams(boundary_erode=0)
    for img, plate, mask in zip(*rgb_scene):
        fg = subtract_background(img, plate, params)
        assert iou(fg, mask) >= 0.98
        # and the default erosion removes (nearly) only boundary pixels: it stays inside the mask
        assert (subtract_background(img, plate) & ~mask).sum() <= 0.01 * mask.sum()


def test_inputs_are_not_modified(rgb_scene):
    img, plate = rgb_scene[0][0], rgb_scene[1][0]
    a, b = img.copy(), plate.copy()
    subtract_background(img, plate, SubtractionParams(blur_sigma=1.0))
    np.testing.assert_array_equal(img, a)
    np.testing.assert_array_equal(plate, b)


def _background_patch(mask: np.ndarray, size: int = 60) -> tuple[slice, slice]:
    """A square of background well away from the person (their mask dilated by 10 px)."""
    away = ~cv2.dilate(mask.astype(np.uint8), np.ones((21, 21), np.uint8)).astype(bool)
    h, w = mask.shape
    for y in range(h - size, 0, -size // 2):  # low in the image: the floor, where shadows fall
        for x in range(0, w - size, size // 2):
            if away[y : y + size, x : x + size].all():
                return slice(y, y + size), slice(x, x + size)
    raise AssertionError("no free background patch")


def test_cast_shadow_is_not_foreground(rgb_scene):
    for img, plate, mask in zip(*rgb_scene):
        sy, sx = _background_patch(mask)
        shadowed = img.copy()
        # a cast shadow: 40 % darker, same colour direction
        shadowed[sy, sx] = np.round(shadowed[sy, sx].astype(float) * 0.6).astype(np.uint8)
        fg = subtract_background(shadowed, plate)
        assert not fg[sy, sx].any()
        assert iou(fg, mask) >= 0.9
    # and a soft-edged shadow touching the person's feet
    img, plate, mask = rgb_scene[0][0], rgb_scene[1][0], rgb_scene[2][0]
    ys, xs = np.nonzero(mask)
    foot_y, cx = ys.max(), int(xs[ys >= ys.max() - 3].mean())
    yy, xx = np.mgrid[: mask.shape[0], : mask.shape[1]]
    blob = np.exp(-(((xx - cx) / 70.0) ** 2 + ((yy - foot_y) / 12.0) ** 2))
    factor = 1.0 - 0.4 * blob * ~mask
    shadowed = np.round(img.astype(float) * factor[..., None]).astype(np.uint8)
    fg = subtract_background(shadowed, plate)
    assert (fg & ~mask).sum() <= 0.01 * mask.sum()


def test_coloured_object_is_foreground(rgb_scene):
    """Negative control of the shadow test: the same patch recoloured (not just darkened) is foreground."""
    img, plate, mask = rgb_scene[0][0], rgb_scene[1][0], rgb_scene[2][0]
    sy, sx = _background_patch(mask)
    painted = img.copy()
    painted[sy, sx] = (30, 160, 40)
    fg = subtract_background(painted, plate)
    assert fg[sy, sx].mean() > 0.8


@pytest.mark.parametrize("gain", [0.9, 1.1])
def test_global_gain_change_creates_no_foreground(rgb_scene, gain):
    for img, plate, mask in zip(*rgb_scene):
        ref = subtract_background(img, plate)
        brighter = np.clip(np.round(img.astype(float) * gain), 0, 255).astype(np.uint8)
        fg = subtract_background(brighter, plate)
        # nothing new appears away from the person (the reference itself may fill small gaps between limbs)
        near = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert not (fg & ~ref & ~near).any()
        assert iou(fg, ref) >= 0.97
        assert iou(fg, mask) >= 0.9
        empty = np.clip(np.round(plate.astype(float) * gain), 0, 255).astype(np.uint8)
        assert not subtract_background(empty, plate).any()


def test_identical_image_and_plate_give_nothing(rgb_scene):
    plate = rgb_scene[1][0]
    assert not subtract_background(plate, plate).any()


def test_subtraction_rejects_bad_shapes():
    a = np.zeros((10, 10, 3), np.uint8)
    with pytest.raises(ValueError, match="must both be"):
        subtract_background(a, np.zeros((10, 11, 3), np.uint8))
    with pytest.raises(ValueError, match="must both be"):
        subtract_background(a[..., 0], a[..., 0])


# --- given masks ----------------------------------------------------------------------------------------------
def test_binarize_mask():
    m = np.array([[0, 127, 128, 255]], np.uint8)
    np.testing.assert_array_equal(binarize_mask(m), [[False, False, True, True]])
    np.testing.assert_array_equal(binarize_mask(m, threshold=0), [[False, True, True, True]])
    rgb = np.zeros((1, 4, 3), np.uint8)
    rgb[0, 2, 1] = 200  # any channel counts
    np.testing.assert_array_equal(binarize_mask(rgb), [[False, False, True, False]])
    b = np.array([[True, False]])
    out = binarize_mask(b)
    np.testing.assert_array_equal(out, b)
    assert out is not b  # a copy: callers may modify it
    assert binarize_mask(np.array([[0.0, 200.0]])).tolist() == [[False, True]]


def test_iou():
    a = np.zeros((4, 4), bool)
    b = a.copy()
    assert iou(a, b) == 1.0
    a[:2] = True
    b[1:3] = True
    assert iou(a, b) == pytest.approx(4 / 12)


def _square_with_noise():
    fg = np.zeros((200, 200), bool)
    fg[40:160, 50:150] = True  # the person
    fg[5:8, 5:8] = True  # small blobs outside
    fg[180:182, 100:103] = True
    fg[90:92, 90:92] = False  # small holes inside
    fg[60, 120] = False
    fg[100:140, 60:100] = False  # a large hole (40x40 = 16 % of the area): a real gap, kept
    return fg


def test_clean_silhouette_removes_blobs_and_fills_small_holes():
    fg = _square_with_noise()
    plain = SubtractionParams(morph_radius=0, boundary_erode=0)
    out = clean_silhouette(fg, plain)
    assert not out[:20, :20].any() and not out[175:, :].any()  # blobs gone
    assert out[90:92, 90:92].all() and out[60, 120]  # small holes filled
    assert not out[101:139, 61:99].any()  # large hole kept
    expected = np.zeros_like(fg)
    expected[40:160, 50:150] = True
    expected[100:140, 60:100] = False
    np.testing.assert_array_equal(out, expected)


def test_clean_silhouette_defaults():
    fg = _square_with_noise()
    out = clean_silhouette(fg)  # opening/closing radius 1 and a 1 px boundary erosion
    square = np.zeros_like(fg)
    square[40:160, 50:150] = True
    inner = square.copy()
    inner[100:140, 60:100] = False
    core = cv2.erode(inner.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert not (out & ~square).any()
    assert out[core].all()
    assert not out[:20, :20].any()


def test_clean_silhouette_keeps_big_second_component_and_border_gaps():
    fg = np.zeros((100, 100), bool)
    fg[10:60, 10:40] = True
    fg[10:60, 60:90] = True  # a second body part of similar size: kept
    fg[0:20, 45:55] = True  # touches the top border
    fg[0:5, 48:52] = False  # a notch open to the border: not a hole
    out = clean_silhouette(fg, SubtractionParams(morph_radius=0, boundary_erode=0))
    assert out[30, 20] and out[30, 75]
    assert not out[0:5, 48:52].any()


def test_clean_silhouette_of_nothing_is_empty():
    out = clean_silhouette(np.zeros((10, 10), bool))
    assert out.shape == (10, 10) and not out.any()


def test_close_gaps_seals_thin_cracks_but_keeps_real_gaps():
    from hullpose.hull.silhouettes import close_gaps

    m = np.zeros((60, 80), bool)
    m[10:50, 10:30] = True
    m[10:50, 31:50] = True  # a one-pixel crack at column 30
    m[10:50, 70:78] = True  # a 20-pixel gap before this bar
    out = close_gaps(m, 2)
    assert out[12:48, 30].all()  # (a disk cannot close the crack's last pixel at a corner)
    assert not out[30, 52:68].any()
    added = np.argwhere(out & ~m)
    assert len(added) >= 36 and np.all(added[:, 1] == 30)  # only the crack was filled
    assert np.array_equal(close_gaps(m, 0), m)


# --- ragged silhouettes ------------------------------------------------------------------------------------
def _ragged(mask: np.ndarray, seed: int, per_100px: float = 6.0, bulges: bool = True) -> np.ndarray:
    """Segmentation noise along the whole outline: rectangles of 2-10 px bitten out of (or stuck onto) it."""
    rng = np.random.default_rng(seed)
    m8 = mask.astype(np.uint8)
    ys, xs = np.nonzero(m8 - cv2.erode(m8, np.ones((3, 3), np.uint8)))
    out = mask.copy()
    for k in rng.choice(len(ys), size=int(len(ys) * per_100px / 100), replace=False):
        h, w = rng.integers(2, 11, size=2)
        y0, x0 = max(ys[k] - h // 2, 0), max(xs[k] - w // 2, 0)
        out[y0 : y0 + h, x0 : x0 + w] = bulges and rng.random() < 0.5
    return out


@pytest.fixture(scope="module")
def smooth_masks():
    cams = syn.ring_cameras(4, size=(1280, 960))
    return syn.render_masks(cams, syn.motion_pose("walk", 10, 30.0))


def test_boundary_roughness_tells_ragged_outlines_from_smooth_ones(smooth_masks):
    from hullpose.hull.silhouettes import RaggedParams, boundary_roughness

    limit = RaggedParams().roughness
    for i, m in enumerate(smooth_masks):
        assert boundary_roughness(m) < limit / 2
        assert boundary_roughness(_ragged(m, seed=i)) > 1.5 * limit
    assert boundary_roughness(np.zeros((50, 60), bool)) == 0.0


def test_small_clean_silhouettes_with_limbs_a_pixel_apart_are_not_ragged():
    """In a small image a hanging arm runs a pixel or two from the torso, and a 1-pixel closing fills
    that gap along its whole length: one long spot of change, not an outline bitten all along."""
    from hullpose.hull.silhouettes import RaggedParams, boundary_roughness, bounding_rect, close_ragged

    params = RaggedParams()
    limit = params.roughness
    cams = syn.ring_cameras(4, size=(480, 360), height=1.2, phase=90.0)  # 01 and 03 face the person, at hip height
    for frame in (0, 10, 20):
        masks = syn.render_masks(cams, syn.motion_pose("squat", frame, 30.0))
        assert all(params.min_size <= max(bounding_rect(m)[2:]) < 300 for m in masks)  # judged, and small
        assert all(boundary_roughness(m) < 0.7 * limit for m in masks)
        assert close_ragged(masks)[1] == [0] * len(masks)
        assert all(boundary_roughness(_ragged(m, seed=frame + i)) > 1.5 * limit for i, m in enumerate(masks))


def test_close_ragged_keeps_the_radius_within_a_share_of_a_small_silhouette():
    """A body 200-300 px tall has few noise notches, and its real gaps (between the legs, beside the arms)
    take their high percentile: the radius stays within 2 % of the silhouettes' size instead."""
    from hullpose.hull.silhouettes import RaggedParams, bounding_rect, close_ragged, notch_radii

    params = RaggedParams()
    cams = syn.ring_cameras(4, size=(480, 360))
    bitten = [_ragged(m, seed=i, bulges=False) for i, m in enumerate(syn.render_masks(cams, syn.motion_pose("walk", 10, 30.0)))]
    size = float(np.median([max(bounding_rect(m)[2:]) for m in bitten]))
    uncapped = int(np.ceil(np.percentile(np.concatenate([notch_radii(m, params.max_radius) for m in bitten]), params.notch_percentile)))
    _, radii = close_ragged(bitten)
    assert uncapped > params.max_relative_radius * size  # the cap binds here
    assert set(radii) == {max(1, int(params.max_relative_radius * size))}
    _, free = close_ragged(bitten, RaggedParams(max_relative_radius=1.0))
    assert set(free) == {uncapped}


def test_boundary_roughness_above_a_threshold_decides_as_the_full_measure(smooth_masks):
    from hullpose.hull.silhouettes import boundary_roughness

    masks = list(smooth_masks) + [_ragged(m, seed=i) for i, m in enumerate(smooth_masks)]
    for m in masks:
        full = boundary_roughness(m)
        for above in (0.5 * full, full, 2 * full + 1e-3):
            assert (boundary_roughness(m, above=above) > above) == (full > above)


def test_notch_radii_are_the_notches_half_widths():
    from hullpose.hull.silhouettes import notch_radii

    m = np.zeros((300, 400), bool)
    m[50:250, 50:350] = True
    m[50:90, 100:110] = False  # 10 px wide: half-width 5
    m[50:90, 200:220] = False  # 20 px wide: half-width 10
    radii = np.sort(notch_radii(m, max_radius=16))
    assert len(radii) == 2
    np.testing.assert_allclose(radii, [5, 10], atol=1.0)
    # a closing of 8 px fills the narrow notch and only the corners at the wide one's mouth
    assert notch_radii(m, max_radius=8).max() == pytest.approx(5, abs=1.0)
    assert len(notch_radii(np.zeros((20, 20), bool))) == 0


def test_octagon_closing_is_near_a_disk_closing(smooth_masks):
    from hullpose.hull.silhouettes import _closed, _crop, _disk

    for m in smooth_masks[:2]:
        crop = _crop(_ragged(m, seed=7), 15)
        ours = _closed(crop, 12).astype(bool)
        disk = cv2.morphologyEx(crop, cv2.MORPH_CLOSE, _disk(12)).astype(bool)
        assert (ours >= crop.astype(bool)).all()  # a closing only adds
        assert np.count_nonzero(ours != disk) < 0.02 * np.count_nonzero(disk)


def test_close_ragged_leaves_smooth_masks_alone(smooth_masks):
    from hullpose.hull.silhouettes import close_ragged

    out, radii = close_ragged(smooth_masks)
    assert radii == [0] * len(smooth_masks)
    assert all(a is b for a, b in zip(out, smooth_masks))


def test_close_ragged_closes_the_bites_of_ragged_masks(smooth_masks):
    from concurrent.futures import ThreadPoolExecutor

    from hullpose.hull.silhouettes import RaggedParams, close_ragged

    bitten = [_ragged(m, seed=i, bulges=False) for i, m in enumerate(smooth_masks)]
    bitten[0] = smooth_masks[0]  # one clean camera among ragged ones stays untouched
    out, radii = close_ragged(bitten)
    radius = radii[1]
    assert 5 <= radius <= RaggedParams().max_radius  # bites of 2-10 px: half-widths up to 5 px
    assert radii == [0] + [radius] * (len(bitten) - 1)
    assert out[0] is bitten[0]
    for m, b, o in zip(smooth_masks[1:], bitten[1:], out[1:]):
        assert (o >= b).all()  # a closing only adds
        lost_before = 1 - np.count_nonzero(b & m) / np.count_nonzero(m)
        lost_after = 1 - np.count_nonzero(o & m) / np.count_nonzero(m)
        assert lost_before > 0.03 and lost_after < 0.5 * lost_before  # bites at convex corners are no notches
        # and little besides: the closing also fills real gaps narrower than its radius (between the legs)
        assert np.count_nonzero(o & ~m) < 0.1 * np.count_nonzero(m)
    with ThreadPoolExecutor(2) as pool:
        threaded, r2 = close_ragged(bitten, per_mask=lambda fn, n: list(pool.map(fn, range(n))))
    assert r2 == radii and all((a == b).all() for a, b in zip(threaded, out))
    off, r0 = close_ragged(bitten, RaggedParams(roughness=0))
    assert r0 == [0] * len(bitten) and all(a is b for a, b in zip(off, bitten))


@pytest.mark.parametrize("shape", [(1, 1), (7, 5), (40, 33), (64, 64)])
def test_label_areas_count_as_bincount(shape):
    rng = np.random.default_rng(shape[0])
    labels = rng.integers(0, 6, size=shape).astype(np.int32)
    labels[: shape[0] // 2] = 2  # long runs of one label
    np.testing.assert_array_equal(_label_areas(labels, 9), np.bincount(labels.ravel(), minlength=9))
