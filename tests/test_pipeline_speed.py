"""The fast paths of the per-frame silhouettes and bounding box give exactly what the straightforward code gave.

* :func:`fill_small_holes` labels only the silhouette's bounding rectangle; the reference labels the whole
  image (the code it replaced, kept here).
* :meth:`Reconstructor.silhouettes` makes the cameras' silhouettes in worker threads; the reference is the
  plain loop over cameras.
* :func:`bounding_box` takes the box from the frustum polytope's vertices (qhull); the reference is the six
  linear programs, reached by disabling the fast path.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.hull import volume
from hullpose.io.capture import open_capture
from hullpose.io.cameras import Camera, CameraGroup, look_at
from hullpose.hull.carving import visual_hull
from hullpose.errors import CaptureError, ReconstructionError
from hullpose.pipeline import PipelineOptions, Reconstructor
from hullpose.hull.silhouettes import (
    _disk,
    binarize_mask,
    clean_silhouette,
    close_gaps,
    close_ragged,
    fill_small_holes,
    subtract_background,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def fill_small_holes_reference(mask: np.ndarray, max_fraction: float) -> np.ndarray:
    """Connected components of the whole image's background (the straightforward version)."""
    out = np.asarray(mask, bool)
    _, hl, hstats, _ = cv2.connectedComponentsWithStats((~out).astype(np.uint8), connectivity=4)
    x, y, w, h = (hstats[:, k] for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
    touches_border = (x == 0) | (y == 0) | (x + w == out.shape[1]) | (y + h == out.shape[0])
    small_hole = ~touches_border & (hstats[:, cv2.CC_STAT_AREA] <= max_fraction * out.sum())
    if small_hole.any():
        out = out | small_hole[hl]
    return out


def _random_mask(rng: np.random.Generator, shape=(48, 64)) -> np.ndarray:
    """Blobs (some cut by the image border) with holes of many sizes, some holes open to the border."""
    h, w = shape
    yy, xx = np.mgrid[:h, :w]
    m = np.zeros(shape, bool)
    for _ in range(rng.integers(1, 4)):
        cy, cx = rng.uniform(-5, h + 5), rng.uniform(-5, w + 5)
        ry, rx = rng.uniform(3, h * 0.6), rng.uniform(3, w * 0.6)
        m |= ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1
    for _ in range(rng.integers(0, 12)):
        cy, cx, r = rng.uniform(0, h), rng.uniform(0, w), rng.uniform(0.3, 6)
        m &= ~((yy - cy) ** 2 + (xx - cx) ** 2 <= r * r)
    m ^= rng.random(shape) < rng.choice([0.0, 0.01, 0.05])  # salt and pepper: one-pixel holes and specks
    return m


@pytest.mark.parametrize("seed", range(60))
def test_fill_small_holes_matches_whole_image_labelling(seed):
    rng = np.random.default_rng(seed)
    m = _random_mask(rng)
    for frac in (0.0, 0.001, 0.01, 0.05, 0.3, 1.0, 2.0):
        got = fill_small_holes(m, frac)
        assert got.dtype == bool
        np.testing.assert_array_equal(got, fill_small_holes_reference(m, frac), err_msg=f"max_fraction {frac}")


def test_fill_small_holes_edge_cases():
    empty = np.zeros((10, 12), bool)
    full = np.ones((10, 12), bool)
    assert not fill_small_holes(empty, 0.5).any() and fill_small_holes(full, 0.5).all()
    ring = np.zeros((10, 12), bool)
    ring[:5, :5] = True
    ring[1:4, 1:4] = False  # a hole next to, not touching, the top-left image corner
    notch = ring.copy()
    notch[0, 2] = False  # the hole opened to the top border: no longer a hole
    cut = np.zeros((10, 12), bool)
    cut[:, 3:9] = True  # the silhouette spans the image's height ...
    cut[0, 5:7] = False  # ... a notch in the top border and a hole one pixel below it
    cut[2, 5] = False
    uint8 = (ring * 255).astype(np.uint8)
    for m in (empty, full, ring, notch, cut, ring.T.copy(), np.asfortranarray(cut), ring[:, ::-1]):
        for frac in (0.0, 0.1, 1.0):
            np.testing.assert_array_equal(fill_small_holes(m, frac), fill_small_holes_reference(m, frac))
    assert fill_small_holes(ring, 1.0).sum() == 25 and fill_small_holes(notch, 1.0).sum() == notch.sum()
    np.testing.assert_array_equal(fill_small_holes(uint8, 1.0), fill_small_holes_reference(uint8, 1.0))
    assert fill_small_holes(ring, 0.0) is ring  # nothing filled: the input itself, as before


@pytest.mark.parametrize("seed", range(10))
def test_clean_silhouette_matches_whole_image_hole_filling(seed, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    fg = _random_mask(rng, (60, 80))
    got = clean_silhouette(fg)
    import hullpose.hull.silhouettes as sil

    monkeypatch.setattr(sil, "fill_small_holes", fill_small_holes_reference)
    np.testing.assert_array_equal(got, sil.clean_silhouette(fg))


def close_gaps_reference(mask: np.ndarray, radius: int) -> np.ndarray:
    """The closing on the bounding box, written into a full copy of the mask (the code it replaced)."""
    m = np.asarray(mask, bool)
    if radius <= 0:
        return m.copy()
    x, y, w, h = cv2.boundingRect(m.view(np.uint8))
    out = m.copy()
    if w == 0:
        return out
    pad = radius + 1
    crop = np.zeros((h + 2 * pad, w + 2 * pad), np.uint8)
    crop[pad:-pad, pad:-pad] = m[y : y + h, x : x + w]
    closed = cv2.morphologyEx(crop, cv2.MORPH_CLOSE, _disk(radius))[pad:-pad, pad:-pad]
    out[y : y + h, x : x + w] |= closed > 0
    return out


@pytest.mark.parametrize("seed", range(20))
def test_close_gaps_matches_the_full_copy(seed):
    m = _random_mask(np.random.default_rng(200 + seed))
    for radius in (0, 1, 2, 4):
        got = close_gaps(m, radius)
        assert got.dtype == bool and not np.shares_memory(got, m)
        np.testing.assert_array_equal(got, close_gaps_reference(m, radius))
    empty = np.zeros_like(m)
    assert not close_gaps(empty, 2).any() and not np.shares_memory(close_gaps(empty, 2), empty)


# --- Reconstructor.silhouettes: threads versus the plain loop -----------------------------------------------
def _plain_silhouettes(rec: Reconstructor, frame: int) -> list[np.ndarray]:
    return close_ragged(_plain_raw_silhouettes(rec, frame), rec.options.ragged)[0]


def _plain_raw_silhouettes(rec: Reconstructor, frame: int) -> list[np.ndarray]:
    cap, n = rec.capture, len(rec.capture.cameras)
    if rec.source == "mask":
        return [fill_small_holes_reference(binarize_mask(cap.read_mask(i, frame)), rec.options.mask_hole_fraction) for i in range(n)]
    if rec.source == "subtract":
        plates = [cap.read_background(i) for i in range(n)]
        return [subtract_background(cap.read_image(i, frame), plates[i], rec.options.subtraction) for i in range(n)]
    models = rec._learn_adaptive()
    return [models[i].apply(cap.read_image(i, frame)) for i in range(n)]


def _poke_holes(capture: Path) -> None:
    """Mask noise: one- and few-pixel holes inside every silhouette, and a notch open to the outside."""
    rng = np.random.default_rng(7)
    for png in sorted((capture / "mask").glob("*/*.png")):
        m = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
        ys, xs = np.nonzero(m > 127)
        for k in rng.choice(len(ys), size=min(12, len(ys)), replace=False):
            m[ys[k] : ys[k] + rng.integers(1, 3), xs[k] : xs[k] + rng.integers(1, 3)] = 0
        cv2.imwrite(str(png), m)


@pytest.mark.parametrize("source", ["mask", "subtract", "adaptive"])
def test_threaded_silhouettes_equal_the_plain_loop(capture_copy, source):
    _poke_holes(capture_copy)
    opts = PipelineOptions(silhouettes=source, mask_hole_fraction=0.01)
    fast = Reconstructor(open_capture(capture_copy), opts)
    plain = Reconstructor(open_capture(capture_copy), opts)
    filled = 0
    for f in fast.capture.frames:
        got, ref = fast.silhouettes(f), _plain_silhouettes(plain, f)
        assert len(got) == len(ref) == len(fast.capture.cameras)
        for g, r in zip(got, ref):
            assert g.dtype == bool and g.shape == r.shape
            np.testing.assert_array_equal(g, r)
        if source == "mask":
            filled += sum(int(g.sum() - plain.capture.read_mask(i, f).sum()) for i, g in enumerate(got))
    assert source != "mask" or filled > 0  # the poked holes were there to fill


def test_threaded_silhouettes_raise_for_the_first_bad_camera(capture_copy):
    cap = open_capture(capture_copy)
    rec = Reconstructor(cap, PipelineOptions(silhouettes="mask"))
    for name in (cap.cameras[1].name, cap.cameras[3].name):
        (capture_copy / "mask" / name / "000001.png").write_bytes(b"not a png")
    with pytest.raises(CaptureError, match=f"mask/{cap.cameras[1].name}/000001.png"):
        rec.silhouettes(1)
    assert len(rec.silhouettes(0)) == len(cap.cameras)  # the pool survives a failed frame


# --- bounding box: vertices versus linear programs ----------------------------------------------------------
def _lp_only(monkeypatch):
    monkeypatch.setattr(volume, "_box_from_vertices", lambda A: None)


def _scenes():
    cams8 = syn.ring_cameras(8, size=(320, 240))
    cams_d = syn.ring_cameras(6, size=(320, 240), distortion=-0.2)
    for cams in (cams8, cams_d, syn.ring_cameras(3, size=(200, 150)), syn.ring_cameras(4, size=(160, 120))):
        for motion, frame in (("stand", 0), ("walk", 7), ("walk", 33), ("squat", 30)):
            yield cams, syn.render_masks(cams, syn.motion_pose(motion, frame, 30.0))
    # a camera looking off to the side: its silhouette is cut by the image border (that side is no bound)
    c0 = cams8[0]
    K = c0.K.copy()
    K[0, 2] -= 160.0
    off = [Camera(c0.name, K, None, c0.R, c0.t, c0.size)] + cams8[1:]
    masks = syn.render_masks(off, syn.motion_pose("walk", 7, 30.0))
    assert masks[0][:, 0].any()
    yield off, masks
    masks = syn.render_masks(cams8, syn.motion_pose("walk", 7, 30.0))
    masks[2] = np.zeros_like(masks[2])  # an empty silhouette is left out
    yield cams8, masks


def test_bounding_box_equals_the_linear_programs(monkeypatch):
    fast_taken = 0
    real = volume._box_from_vertices

    def spy(A):
        nonlocal fast_taken
        out = real(A)
        fast_taken += out is not None
        return out

    scenes = list(_scenes())
    monkeypatch.setattr(volume, "_box_from_vertices", spy)
    fast = [volume.bounding_box(CameraGroup(c), m) for c, m in scenes]
    assert fast_taken == len(scenes)
    _lp_only(monkeypatch)
    for (cams, _), a, (c, m) in zip(scenes, fast, scenes):
        b = volume.bounding_box(CameraGroup(c), m)
        scale = np.abs(b.hi - b.lo).max()
        np.testing.assert_allclose(a.lo, b.lo, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(a.hi, b.hi, rtol=0, atol=1e-9 * scale)
        assert a.used == b.used and a.notes == b.notes


def test_bounding_box_fast_path_in_millimetres(monkeypatch):
    cams = syn.ring_cameras(8, size=(320, 240))
    masks = syn.render_masks(cams, syn.motion_pose("walk", 7, 30.0))
    mm = [Camera(c.name, c.K, c.dist, c.R, c.t * 1000.0, c.size) for c in cams]
    a = volume.bounding_box(CameraGroup(mm), masks)
    _lp_only(monkeypatch)
    b = volume.bounding_box(CameraGroup(mm), masks)
    np.testing.assert_allclose([a.lo, a.hi], [b.lo, b.hi], rtol=0, atol=1e-9 * 2000)


def test_bounding_box_errors_come_from_the_linear_programs(sphere_masks, orbit_cameras):
    """Empty and unbounded regions are not boxed by the vertex path; the LPs name them as before."""
    centre, radius = np.array([0.1, -0.05, 1.0]), 0.3
    cams = []
    for i, x in enumerate((-0.05, 0.05)):  # side by side, looking the same way: unbounded
        R, t = look_at(np.array([x, -3.0, 1.0]), np.array([x, 0.0, 1.0]))
        cams.append(Camera(f"p{i}", [[600, 0, 159.5], [0, 600, 119.5], [0, 0, 1]], None, R, t, (320, 240)))
    masks = sphere_masks(cams, centre, radius)
    rows = [c.frustum(volume.silhouette_rect(m)) for c, m in zip(cams, masks)]
    A = np.vstack(rows)
    assert volume._box_from_vertices(A / np.linalg.norm(A[:, :3], axis=1, keepdims=True)) is None
    with pytest.raises(ReconstructionError, match="unbounded"):
        volume.bounding_box(CameraGroup(cams), masks)
    ring = orbit_cameras([10.0], [8])
    masks = sphere_masks(ring, centre, radius)
    shifted = [c if i % 2 == 0 else Camera(c.name, c.K, None, c.R, c.t - c.R @ np.array([5.0, 0.0, 0.0]), c.size) for i, c in enumerate(ring)]
    with pytest.raises(ReconstructionError, match="do not intersect"):
        volume.bounding_box(CameraGroup(shifted), masks)


# --- the shared captures (skipped without them) ---------------------------------------------------------------
@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared data not found at {SHARED}")
@pytest.mark.parametrize("name", ["walk", "walk_left_6cam_distorted"])
def test_shared_capture_silhouettes_and_hull_unchanged(name, monkeypatch):
    cap = open_capture(SHARED / name)
    fast, plain = Reconstructor(cap), Reconstructor(open_capture(SHARED / name))
    for f in cap.frames[::25]:
        masks = fast.silhouettes(f)
        ref = _plain_silhouettes(plain, f)
        for g, r in zip(masks, ref):
            np.testing.assert_array_equal(g, r)
        with monkeypatch.context() as mp:
            hull = visual_hull(cap.cameras, masks, grid_height=64)
            _lp_only(mp)
            ref_hull = visual_hull(cap.cameras, masks, grid_height=64)
        assert hull.shape == ref_hull.shape
        np.testing.assert_allclose(hull.origin, ref_hull.origin, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(hull.occupancy, ref_hull.occupancy)
