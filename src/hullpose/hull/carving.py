"""Shape-from-silhouette: carve the visual hull out of a voxel grid.

A voxel is kept when its centre projects inside the silhouette of every camera (lens distortion
applied). A voxel that projects outside a camera's image is not carved by that camera (it was not
seen), but it must be inside at least two silhouettes. Options: keep voxels that fall outside at most
``N - min_views`` silhouettes (to survive one bad mask), and a conservative test of the voxel's
projected footprint instead of its centre.

Speed: world-to-camera coordinates are affine in the voxel indices, so each camera's contribution
along each grid axis is tabulated once and a voxel's camera coordinates are three additions. The grid
is decided a box at a time (16^3 voxels, halved down to 2^3): a box's corners bound the pixels of all
its voxel centres (:func:`_box_bounds`), and a summed-area table says whether that pixel rectangle is
all background (every voxel misses), all silhouette (every voxel hits) or mixed; only the cameras still
undecided are tested on the halves, and only 2^3 boxes that some camera leaves undecided are tested voxel
by voxel, with exactly the per-voxel test, so the result does not depend on the boxes. Undecided
cameras are tested likeliest-to-miss first and a voxel stops at its first miss. The kernel is
numba-parallel over columns of boxes (each writes its own voxels: deterministic).

Carve at grid 256 on the shared captures, one core, old and new interleaved, median of 5 frames: the five
8-camera captures 25-29 -> 10-13 ms, 6 distorted cameras 49 -> 11.5 ms, 4 cameras 25 -> 11 ms (the
per-block-of-8^3 sphere test before); conservative carving 110-150 -> 19-25 ms. The masks are cropped to
the grid's footprint in each image (:func:`_grid_windows`) before their bounding rectangles are searched.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import cv2
import numpy as np
from numba import njit, prange

from hullpose.io.cameras import CameraGroup
from hullpose.errors import ReconstructionError
from hullpose.hull.silhouettes import close_gaps, close_gaps_crop
from hullpose.hull.volume import DEFAULT_GRID_HEIGHT, Volume, bounding_box, bounding_box_fused, grid_for_box


def _crop_masks(
    masks: list[np.ndarray], windows: np.ndarray | None = None, margin: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each silhouette cropped to its bounding rectangle (plus ``margin``), zero-padded into one stack.

    Outside its crop a mask is all background, so the kernels only ever read (and the summed-area
    tables only ever cover) the crops: a person fills a few percent of a studio frame. With ``windows``
    (C, 4: u0, v0, u1, v1 inclusive) only the silhouette inside each camera's window is kept and searched:
    the caller never reads a pixel outside it. Scanning the whole 1600x1200 frames for the rectangle took
    1.6 of the 8 ms of a walk carve; inside the grid's windows it takes 0.45 ms.

    Returns the (C, h, w) uint8 stack, the crops' offsets (C, 2) as (x, y) and the crops' sizes (C, 2) as (w, h).
    """
    crops, offsets, shapes = [], [], []
    for c, m in enumerate(masks):
        m8 = np.ascontiguousarray(m, dtype=bool).view(np.uint8)
        wx0, wy0, wx1, wy1 = (0, 0, m8.shape[1] - 1, m8.shape[0] - 1) if windows is None else windows[c]
        x, y, w, h = cv2.boundingRect(m8[wy0 : wy1 + 1, wx0 : wx1 + 1]) if wx1 >= wx0 and wy1 >= wy0 else (0, 0, 0, 0)
        if w == 0 or h == 0:
            crops.append(np.zeros((1, 1), np.uint8))
            offsets.append((0, 0))
            shapes.append((1, 1))
            continue
        x0, y0 = max(wx0 + x - margin, wx0), max(wy0 + y - margin, wy0)
        x1, y1 = min(wx0 + x + w + margin, wx1 + 1), min(wy0 + y + h + margin, wy1 + 1)
        crops.append(m8[y0:y1, x0:x1])
        offsets.append((x0, y0))
        shapes.append((x1 - x0, y1 - y0))
    hmax = max(c.shape[0] for c in crops)
    wmax = max(c.shape[1] for c in crops)
    stack = np.zeros((len(crops), hmax, wmax), np.uint8)
    for c, crop in enumerate(crops):
        stack[c, : crop.shape[0], : crop.shape[1]] = crop
    return stack, np.array(offsets, np.int64), np.array(shapes, np.int64)


def _axis_tables(cameras: CameraGroup, origin: np.ndarray, voxel_size: float, shape: tuple[int, int, int]):
    """Per camera and grid axis, the camera-coordinate contribution of each index: (C, n_axis, 3) ×3."""
    C = len(cameras)
    tabs = [np.zeros((C, n, 3)) for n in shape]
    for c, cam in enumerate(cameras):
        base = cam.R @ origin + cam.t
        for a, n in enumerate(shape):
            step = cam.R[:, a] * voxel_size
            tabs[a][c] = np.arange(n)[:, None] * step[None, :]
        tabs[0][c] += base  # the constant term rides on the first axis
    return tabs


def _depth_floors(tx: np.ndarray, ty: np.ndarray, tz: np.ndarray) -> np.ndarray:
    """Per camera, the least depth at which a box's corners are trusted to bound its centres' pixels: 1 % of
    the largest magnitude S of a voxel's table summands. A depth summed to within 1e-15 S is then right to
    1e-13 relative, so the per-voxel projections round by less than 1e-7 pixel (on bounds under 1e6
    pixels), inside the box rectangles' 1e-6 pixel slack. Nearer the camera's plane (tens of centimetres
    for a studio rig) boxes are left to the per-voxel test."""
    return 1e-2 * sum(np.abs(t).sum(axis=2).max(axis=1) for t in (tx, ty, tz))


def _distortion_kinds(cameras: CameraGroup) -> np.ndarray:
    """Per camera 0 (no distortion), 1 (radial k1 k2 k3 only) or 2 (tangential or rational terms too)."""
    return np.array([(1 if not c.dist[[2, 3, 5, 6, 7]].any() else 2) if c.has_distortion else 0 for c in cameras], np.int64)


def carve(
    cameras: CameraGroup,
    masks: list[np.ndarray],
    origin: np.ndarray,
    voxel_size: float,
    shape: tuple[int, int, int],
    *,
    min_views: int | None = None,
    conservative: bool = False,
    block: int = 16,
    leaf: int = 2,
) -> np.ndarray:
    """Occupancy of the visual hull on a given grid.

    Parameters
    ----------
    cameras : CameraGroup
        C calibrated cameras.
    masks : list of (H, W) ndarray of bool
        One silhouette per camera, in camera order.
    origin : (3,) ndarray
        World position of the centre of voxel [0, 0, 0].
    voxel_size : float
        Voxel edge, world units.
    shape : (int, int, int)
        Grid shape.
    min_views : int, optional
        A voxel survives when it is inside at least this many of the silhouettes that see it
        (default: all of them).
    conservative : bool
        Test whether any silhouette pixel lies in the voxel's projected footprint (a square of the
        projected half-diagonal), rather than only the centre's pixel.
    block : int
        Edge of the voxel boxes decided at once where their whole footprint is inside or outside a
        silhouette, halved while undecided (1 = test every voxel); the result does not depend on it.
    leaf : int
        Boxes of this edge or less are tested voxel by voxel; the result does not depend on it.

    Returns
    -------
    (X, Y, Z) ndarray of bool
    """
    C = len(cameras)
    if len(masks) != C:
        raise ValueError(f"need one mask per camera: {C} cameras, {len(masks)} masks")
    if min_views is None:
        min_views = C
    if not 1 <= min_views <= C:
        raise ValueError(f"min_views must be in 1..{C}, got {min_views}")
    none = np.full(C, -1, np.int64)
    return _carve_weighted(list(cameras), masks, origin, voxel_size, shape, C - min_views, np.ones(C, np.int64), none, conservative, block, leaf)


def carve_fused(
    cameras: CameraGroup,
    strict: list[np.ndarray],
    loose: list[np.ndarray],
    origin: np.ndarray,
    voxel_size: float,
    shape: tuple[int, int, int],
    *,
    tolerance: int = 1,
    conservative: bool = False,
) -> np.ndarray:
    """The visual hull of silhouettes with a confidence: a voxel survives when it is inside every camera's
    ``loose`` silhouette (only confident background carves) and inside all but ``tolerance`` of the
    ``strict`` ones (confident foreground).

    A visual hull is an intersection, so a body part one camera misses is carved away for all; with
    plate subtraction that happens where a person's colour is close to the wall's behind them (a light
    head against a light wall; see :func:`hullpose.hull.silhouettes.subtract_confident`). Here a camera
    that is merely unsure there (its ``loose`` mask holds the pixel) is outvoted by the others, while a
    camera that confidently sees background still carves. A shadow on the floor is unsure in every camera
    and confident in none, so it is carved. This is the hull of Franco & Boyer (2005) with three-level
    evidence per pixel, in one pass: the carving counts a weighted miss per camera (``tolerance + 1`` for
    leaving the loose mask, 1 for leaving only the strict one) and allows ``tolerance``.

    ``strict[c]`` must lie inside ``loose[c]``; ``tolerance`` is 0 to ``C - 2`` (0: the plain hull of
    ``strict``).
    """
    C = len(cameras)
    if len(strict) != C or len(loose) != C:
        raise ValueError(f"need one strict and one loose mask per camera: {C} cameras, {len(strict)} and {len(loose)} masks")
    if not 0 <= tolerance <= max(C - 2, 0):
        raise ValueError(f"tolerance must be in 0..{max(C - 2, 0)} for {C} cameras, got {tolerance}")
    if not conservative:
        return _carve_levels(list(cameras), strict, loose, origin, voxel_size, shape, tolerance)
    weight = np.concatenate([np.ones(C, np.int64), np.full(C, tolerance + 1, np.int64)])
    # a strict hit is a loose hit (strict inside loose): the kernel then skips the loose test (bit masks: 64 cameras)
    partner = np.concatenate([np.arange(C, 2 * C), np.full(C, -1)]).astype(np.int64) if 2 * C <= 64 else np.full(2 * C, -1, np.int64)
    return _carve_weighted(list(cameras) * 2, list(strict) + list(loose), origin, voxel_size, shape, tolerance, weight, partner, conservative, 16, 2)


def _carve_weighted(
    cameras: list,
    masks: list[np.ndarray],
    origin: np.ndarray,
    voxel_size: float,
    shape: tuple[int, int, int],
    allowed_misses: int,
    weight: np.ndarray,
    partner: np.ndarray,
    conservative: bool,
    block: int,
    leaf: int,
) -> np.ndarray:
    """:func:`carve` with a weight per camera's miss: a voxel survives when its weighted misses are at most
    ``allowed_misses`` and at least two silhouettes hold it. ``partner[c]`` (or -1): a camera whose
    silhouette holds camera c's, so that c's hit is its partner's too and the box kernel skips that test."""
    sizes, intr, dist, has_dist, tx, ty, tz, r_safe, curv, curv_dr, z_floor = _projection_tables(cameras, masks, origin, voxel_size, shape)
    radius = float(voxel_size) * np.sqrt(3) / 2 if conservative else 0.0
    windows = _grid_windows(tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, sizes, radius)
    stack, offsets, crop_sizes = _crop_masks(masks, windows)
    weight, partner = np.ascontiguousarray(weight, np.int64), np.ascontiguousarray(partner, np.int64)
    if block <= 1 and not conservative:
        return _carve_centres(tx, ty, tz, intr, dist, has_dist, stack, offsets, crop_sizes, sizes, allowed_misses, weight)
    integral = _integral_images(stack, crop_sizes)
    if block <= 1:
        return _carve_footprint(tx, ty, tz, intr, dist, has_dist, integral, offsets, crop_sizes, sizes, allowed_misses, radius, weight)
    return _carve_blocks(
        tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, stack, integral, offsets, crop_sizes, sizes, allowed_misses,
        radius, block, leaf, weight, partner,
    )


def _projection_tables(cameras: list, masks: list[np.ndarray], origin: np.ndarray, voxel_size: float, shape: tuple[int, int, int]) -> tuple:
    """What the carving kernels read of the cameras and the grid: image sizes (C, 2) from ``masks``,
    intrinsics (C, 5), distortions, their kinds, the per-axis projection tables, the radii up to which each
    lens is monotonic, the curvature tables of the box bounds and each camera's nearest depth."""
    sizes = np.array([[m.shape[1], m.shape[0]] for m in masks], np.int64)
    intr = np.array([[c.K[0, 0], c.K[0, 1], c.K[0, 2], c.K[1, 1], c.K[1, 2]] for c in cameras])
    dist = np.array([c.dist for c in cameras])
    has_dist = _distortion_kinds(cameras)
    tx, ty, tz = _axis_tables(cameras, np.asarray(origin, float), float(voxel_size), tuple(shape))
    r_safe = np.array([_monotonic_radius(tuple(c.dist)) if c.has_distortion else np.inf for c in cameras])
    curv, curv_dr = _curvature_tables(intr, dist, has_dist, r_safe)
    return sizes, intr, dist, has_dist, tx, ty, tz, r_safe, curv, curv_dr, _depth_floors(tx, ty, tz)


Crop = tuple[np.ndarray, tuple[int, int, int, int]]  # a silhouette's rectangle (uint8 0/1) and the rectangle x, y, w, h


def _crop_levels(strict: list[np.ndarray], loose: list[np.ndarray], windows: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`_stack_levels` of full-size masks, cropped to their union inside the grid's windows (:func:`_crop_masks`)."""
    _, offsets, crop_sizes = _crop_masks([np.logical_or(st, lo) for st, lo in zip(strict, loose)], windows)
    crops = []
    for st, lo, (x, y), (w, h) in zip(strict, loose, offsets, crop_sizes):
        rect = (int(x), int(y), int(w), int(h))
        crops.append([(np.ascontiguousarray(m[y : y + h, x : x + w], dtype=bool).view(np.uint8), rect) for m in (st, lo)])
    return _stack_levels([c[0] for c in crops], [c[1] for c in crops])


def _stack_levels(strict: list[Crop], loose: list[Crop]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One mask per camera of the silhouettes' two levels, code ``2 * strict + loose`` (0 background, 1 unsure,
    3 person; 2 only where strict is not inside loose), on the union of the two crops (as
    :func:`hullpose.hull.silhouettes.close_gaps_crop` gives them), zero-padded into one (C, h, w) uint8 stack,
    and the summed-area tables (C, 2, h+1, w+1) of the strict and the loose silhouette.

    Returns the stack, the tables, the crops' offsets (C, 2) as (x, y) and sizes (C, 2) as (w, h).
    """
    rects = []
    for (_, (sx, sy, sw, sh)), (_, (lx, ly, lw, lh)) in zip(strict, loose):
        boxes = [(x, y, x + w, y + h) for x, y, w, h in ((sx, sy, sw, sh), (lx, ly, lw, lh)) if w > 0 and h > 0]
        rects.append((min(b[0] for b in boxes), min(b[1] for b in boxes), max(b[2] for b in boxes), max(b[3] for b in boxes)) if boxes else None)
    hmax = max([r[3] - r[1] for r in rects if r is not None] + [1])
    wmax = max([r[2] - r[0] for r in rects if r is not None] + [1])
    C = len(loose)
    # the kernel reads a camera's level and table only inside its crop (+1): no zeroing of the rest
    stack = np.empty((C, hmax, wmax), np.uint8)
    integral = np.empty((C, 2, hmax + 1, wmax + 1), np.int32)
    offsets = np.zeros((C, 2), np.int64)
    crop_sizes = np.ones((C, 2), np.int64)
    for c, rect in enumerate(rects):
        if rect is None:  # all background: a 1x1 zero crop
            stack[c, 0, 0] = 0
            integral[c, :, :2, :2] = 0
            continue
        x0, y0, x1, y1 = rect
        w, h = x1 - x0, y1 - y0
        offsets[c], crop_sizes[c] = (x0, y0), (w, h)
        planes = []
        for crop, (x, y, cw, ch) in (strict[c], loose[c]):
            if (x, y, cw, ch) == (x0, y0, w, h):
                planes.append(crop)  # (the loose one, as a rule: strict lies inside it)
                continue
            plane = np.zeros((h, w), np.uint8)
            if cw > 0 and ch > 0:
                plane[y - y0 : y - y0 + ch, x - x0 : x - x0 + cw] = crop
            planes.append(plane)
        _fill_levels(planes[0], planes[1], stack[c, :h, :w], integral[c, :, : h + 1, : w + 1])
    return stack, integral, offsets, crop_sizes


@njit(cache=True)
def _fill_levels(strict, loose, level, integral):  # pragma: no cover - numba
    """One pass over a camera's (h, w) strict and loose crops (uint8 0/1): ``level`` = 2 strict + loose, and
    ``integral[0]``, ``integral[1]`` their summed-area tables (as cv2.integral, (h+1, w+1))."""
    h, w = level.shape
    for x in range(w + 1):
        integral[0, 0, x] = 0
        integral[1, 0, x] = 0
    for y in range(h):
        integral[0, y + 1, 0] = 0
        integral[1, y + 1, 0] = 0
        rs = 0
        rl = 0
        for x in range(w):
            st = strict[y, x]
            lo = loose[y, x]
            level[y, x] = 2 * st + lo
            rs += st
            rl += lo
            integral[0, y + 1, x + 1] = integral[0, y, x + 1] + rs
            integral[1, y + 1, x + 1] = integral[1, y, x + 1] + rl


def _carve_levels(
    cameras: list, strict: list[np.ndarray], loose: list[np.ndarray], origin: np.ndarray, voxel_size: float,
    shape: tuple[int, int, int], tolerance: int, crops: tuple | None = None,
) -> np.ndarray:  # fmt: skip
    """:func:`carve_fused` by centres, each camera projected once per voxel or box and its two silhouettes
    read from one mask of both levels (:func:`_carve_blocks_levels`); the same voxels as :func:`_carve_weighted` on
    the 2C strict and loose silhouettes, which projected every voxel twice per camera. ``crops``: the
    levels already stacked (:func:`_stack_levels`; ``strict`` and ``loose`` then only give the image sizes)."""
    sizes, intr, dist, has_dist, tx, ty, tz, r_safe, curv, curv_dr, z_floor = _projection_tables(cameras, loose, origin, voxel_size, shape)
    if crops is None:
        windows = _grid_windows(tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, sizes, 0.0)
        crops = _crop_levels(strict, loose, windows)
    levels, integral, offsets, crop_sizes = crops
    return _carve_blocks_levels(
        tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, levels, integral, offsets, crop_sizes, sizes, int(tolerance), 16, 2
    )


@functools.lru_cache(maxsize=256)
def _monotonic_radius(dist: tuple[float, ...], r_max: float = 4.0, n: int = 4000) -> float:
    """Normalised radius up to which the radial distortion ``r -> r * radial(r^2)`` is increasing.

    Beyond it the distortion folds back (or its rational denominator vanishes): boxes reaching there are
    not bounded (their voxels are tested one by one), and the curvature tables stop there.
    """
    k1, k2, _, _, k3, k4, k5, k6 = np.asarray(dist, float)
    r = np.linspace(0.0, r_max, n)
    r2 = r * r
    den = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    rd = r * (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / np.where(den > 0, den, np.nan)
    bad = ~(np.diff(rd) > 0) | ~np.isfinite(rd[1:])
    return float(r[np.argmax(bad)] * 0.95) if bad.any() else r_max


_CURVATURE_BINS = 64


def _curvature_tables(intr: np.ndarray, dist: np.ndarray, has_dist: np.ndarray, r_safe: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on the second derivatives of each distorted camera's pixel (u, v) over the normalised image plane.

    ``curv[c, b]`` (b < bins) bounds |d2u/dx2|, |d2u/dxdy| and |d2u/dy2| (column 0; column 1 for v) on the
    disc of radius ``(b + 1) * dr[c]``, ``dr = r_safe / (bins - 1)``. Cached per camera (a few ms each).
    """
    curv = np.zeros((len(intr), _CURVATURE_BINS, 2))
    dr = np.ones(len(intr))
    for c in np.flatnonzero(has_dist):
        curv[c], dr[c] = _curvature_table(tuple(intr[c]), tuple(dist[c]), float(r_safe[c]))
    return curv, dr


@functools.lru_cache(maxsize=256)
def _curvature_table(intr: tuple[float, ...], dist: tuple[float, ...], r_safe: float) -> tuple[np.ndarray, float]:
    """One camera's :func:`_curvature_tables`: the largest second derivative (finite differences of the exact
    Jacobian) sampled on a polar grid, 8 rings per bin and 128 directions, doubled for what falls between."""
    bins = _CURVATURE_BINS
    dr = r_safe / (bins - 1)
    r = np.linspace(0.0, bins * dr, 8 * bins + 1)
    th = np.linspace(0.0, 2 * np.pi, 129)[:-1]
    x = (r[:, None] * np.cos(th)[None, :]).ravel()
    y = (r[:, None] * np.sin(th)[None, :]).ravel()
    fx, skew, _, fy, _ = intr
    k1, k2, p1, p2, k3, k4, k5, k6 = dist

    def jacobian(px, py):  # d(u, v)/d(x, y) as in _pixel_jacobian: (u_x, u_y, v_x, v_y)
        r2 = px * px + py * py
        num = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        den = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
        radial = num / den
        dradial = ((k1 + r2 * (2 * k2 + 3 * k3 * r2)) * den - num * (k4 + r2 * (2 * k5 + 3 * k6 * r2))) / (den * den)
        xdx = radial + 2 * px * px * dradial + 2 * p1 * py + 6 * p2 * px
        xdy = 2 * px * py * dradial + 2 * p1 * px + 2 * p2 * py
        ydy = radial + 2 * py * py * dradial + 6 * p1 * py + 2 * p2 * px
        return np.stack([fx * xdx + skew * xdy, fx * xdy + skew * ydy, fy * xdy, fy * ydy])

    h = 1e-5
    dx = (jacobian(x + h, y) - jacobian(x - h, y)) / (2 * h)
    dy = (jacobian(x, y + h) - jacobian(x, y - h)) / (2 * h)
    hu = np.abs(np.stack([dx[0], dx[1], dy[1]])).max(axis=0)  # u_xx, u_xy, u_yy
    hv = np.abs(np.stack([dx[2], dx[3], dy[3]])).max(axis=0)
    ring = np.repeat(np.arange(r.size), th.size)
    table = np.zeros((bins, 2))
    for b in range(bins):
        inside = ring <= 8 * (b + 1)  # the samples on the disc of radius (b + 1) dr
        table[b] = 2.0 * np.array([hu[inside].max(), hv[inside].max()])
    return table, dr


def _integral_images(stack: np.ndarray, crop_sizes: np.ndarray) -> np.ndarray:
    """Summed-area tables (C, H+1, W+1) of the masks' crops, for O(1) pixel counts in a rectangle."""
    integral = np.zeros((stack.shape[0], stack.shape[1] + 1, stack.shape[2] + 1), np.int32)
    for c, (w, h) in enumerate(crop_sizes):
        integral[c, : h + 1, : w + 1] = cv2.integral(stack[c, :h, :w])
    return integral


@njit(cache=True, inline="always")
def _pixel(xc0, xc1, xc2, intr, dist, has_dist, c):  # pragma: no cover - numba
    """Camera coordinates to (distorted) pixel coordinates with OpenCV's rational model.

    ``has_dist[c]`` is 0 (no distortion), 1 (radial k1 k2 k3 only) or 2 (any other). For 1 the rational
    denominator is exactly 1 and the tangential terms exactly 0, so skipping them gives the same bits and
    saves a division (walk_left_6cam_distorted at grid 256: carve 11.3 -> 9.9 ms).
    """
    x = xc0 / xc2
    y = xc1 / xc2
    if has_dist[c] == 1:
        r2 = x * x + y * y
        radial = 1 + r2 * (dist[c, 0] + r2 * (dist[c, 1] + r2 * dist[c, 4]))
        x, y = x * radial, y * radial
    elif has_dist[c]:
        k1, k2, p1, p2, k3, k4, k5, k6 = dist[c, 0], dist[c, 1], dist[c, 2], dist[c, 3], dist[c, 4], dist[c, 5], dist[c, 6], dist[c, 7]
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x, y = xd, yd
    u = intr[c, 0] * x + intr[c, 1] * y + intr[c, 2]
    v = intr[c, 3] * y + intr[c, 4]
    return u, v


@njit(cache=True, inline="always")
def _pixel_jacobian(x, y, intr, dist, c):  # pragma: no cover - numba
    """Pixel (u, v) of normalised point (x, y) through camera c's distortion, and d(u, v)/d(x, y)."""
    k1, k2, p1, p2, k3, k4, k5, k6 = dist[c, 0], dist[c, 1], dist[c, 2], dist[c, 3], dist[c, 4], dist[c, 5], dist[c, 6], dist[c, 7]
    r2 = x * x + y * y
    num = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    radial = num / den
    dradial = ((k1 + r2 * (2 * k2 + 3 * k3 * r2)) * den - num * (k4 + r2 * (2 * k5 + 3 * k6 * r2))) / (den * den)  # d/d(r2)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    xdx = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x
    xdy = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    ydy = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x
    u = intr[c, 0] * xd + intr[c, 1] * yd + intr[c, 2]
    v = intr[c, 3] * yd + intr[c, 4]
    return u, v, intr[c, 0] * xdx + intr[c, 1] * xdy, intr[c, 0] * xdy + intr[c, 1] * ydy, intr[c, 3] * xdy, intr[c, 3] * ydy


@njit(cache=True, inline="always")
def _mask_at(masks, offsets, crop_sizes, c, ui, vi):  # pragma: no cover - numba
    """Silhouette value at image pixel (ui, vi) of camera c (background outside the crop)."""
    x = ui - offsets[c, 0]
    y = vi - offsets[c, 1]
    if x < 0 or y < 0 or x >= crop_sizes[c, 0] or y >= crop_sizes[c, 1]:
        return False
    return masks[c, y, x] != 0


@njit(cache=True, inline="always")
def _rect_sum(integral, offsets, crop_sizes, c, u0, v0, u1, v1):  # pragma: no cover - numba
    """Number of silhouette pixels in the inclusive image rectangle [u0, u1] x [v0, v1] of camera c."""
    x0 = max(u0 - offsets[c, 0], 0)
    y0 = max(v0 - offsets[c, 1], 0)
    x1 = min(u1 - offsets[c, 0], crop_sizes[c, 0] - 1)
    y1 = min(v1 - offsets[c, 1], crop_sizes[c, 1] - 1)
    if x0 > x1 or y0 > y1:
        return 0
    return integral[c, y1 + 1, x1 + 1] - integral[c, y0, x1 + 1] - integral[c, y1 + 1, x0] + integral[c, y0, x0]


_UNSEEN, _MISS, _HIT, _UNKNOWN = -1, 0, 1, 2
_DECIDED = 3  # (two-level carving) a silhouette a larger box decided already


@njit(cache=True, inline="always")
def _centre_test(xc0, xc1, xc2, intr, dist, has_dist, masks, offsets, crop_sizes, sizes, c):  # pragma: no cover - numba
    """Per-voxel test of camera c at the voxel's centre: _HIT when its pixel is silhouette, _MISS when it
    is background, _UNSEEN when the centre is behind the camera or projects outside the image."""
    if xc2 <= 0:
        return _UNSEEN
    u, v = _pixel(xc0, xc1, xc2, intr, dist, has_dist, c)
    ui = int(np.floor(u + 0.5))
    vi = int(np.floor(v + 0.5))
    if ui < 0 or vi < 0 or ui >= sizes[c, 0] or vi >= sizes[c, 1]:
        return _UNSEEN
    return _HIT if _mask_at(masks, offsets, crop_sizes, c, ui, vi) else _MISS


@njit(cache=True, inline="always")
def _footprint_test(xc0, xc1, xc2, intr, dist, has_dist, integral, offsets, crop_sizes, sizes, radius, c):  # pragma: no cover
    """Conservative per-voxel test of camera c: _HIT when a silhouette pixel lies in the voxel's footprint,
    _MISS when none does, _UNSEEN when the footprint is behind the camera or (partly) off the image."""
    if xc2 <= 0:
        return _UNSEEN
    u, v = _pixel(xc0, xc1, xc2, intr, dist, has_dist, c)
    r = max(intr[c, 0], intr[c, 3]) * radius / xc2 * 1.1 + 0.5  # 10 % slack for distortion
    fu0 = int(np.floor(u - r + 0.5))
    fv0 = int(np.floor(v - r + 0.5))
    fu1 = int(np.floor(u + r + 0.5))
    fv1 = int(np.floor(v + r + 0.5))
    u0, v0 = max(fu0, 0), max(fv0, 0)
    u1, v1 = min(fu1, sizes[c, 0] - 1), min(fv1, sizes[c, 1] - 1)
    if u0 > u1 or v0 > v1:
        return _UNSEEN  # footprint entirely outside the image: not seen
    if _rect_sum(integral, offsets, crop_sizes, c, u0, v0, u1, v1) > 0:
        return _HIT
    if u0 != fu0 or v0 != fv0 or u1 != fu1 or v1 != fv1:
        return _UNSEEN  # partly outside the image and empty inside it: not (wholly) seen, not carved
    return _MISS


@njit(cache=True, parallel=True)
def _carve_centres(tx, ty, tz, intr, dist, has_dist, masks, offsets, crop_sizes, sizes, allowed_misses, weight):  # pragma: no cover - numba
    """Centre carving, every voxel by itself: the reference for :func:`_carve_blocks`."""
    C = tx.shape[0]
    nx, ny, nz = tx.shape[1], ty.shape[1], tz.shape[1]
    out = np.zeros((nx, ny, nz), np.bool_)
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                misses = 0
                hits = 0
                for c in range(C):
                    xc0 = tx[c, i, 0] + ty[c, j, 0] + tz[c, k, 0]
                    xc1 = tx[c, i, 1] + ty[c, j, 1] + tz[c, k, 1]
                    xc2 = tx[c, i, 2] + ty[c, j, 2] + tz[c, k, 2]
                    t = _centre_test(xc0, xc1, xc2, intr, dist, has_dist, masks, offsets, crop_sizes, sizes, c)
                    if t == _HIT:
                        hits += 1
                    elif t == _MISS:
                        misses += weight[c]
                        if misses > allowed_misses:
                            break
                out[i, j, k] = misses <= allowed_misses and hits >= 2
    return out


@njit(cache=True, parallel=True)
def _carve_footprint(tx, ty, tz, intr, dist, has_dist, integral, offsets, crop_sizes, sizes, allowed_misses, radius, weight):  # pragma: no cover
    """Conservative carving, every voxel by itself: the reference for :func:`_carve_blocks`."""
    C = tx.shape[0]
    nx, ny, nz = tx.shape[1], ty.shape[1], tz.shape[1]
    out = np.zeros((nx, ny, nz), np.bool_)
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                misses = 0
                hits = 0
                for c in range(C):
                    xc0 = tx[c, i, 0] + ty[c, j, 0] + tz[c, k, 0]
                    xc1 = tx[c, i, 1] + ty[c, j, 1] + tz[c, k, 1]
                    xc2 = tx[c, i, 2] + ty[c, j, 2] + tz[c, k, 2]
                    t = _footprint_test(xc0, xc1, xc2, intr, dist, has_dist, integral, offsets, crop_sizes, sizes, radius, c)
                    if t == _HIT:
                        hits += 1
                    elif t == _MISS:
                        misses += weight[c]
                        if misses > allowed_misses:
                            break
                out[i, j, k] = misses <= allowed_misses and hits >= 2
    return out


@njit(cache=True, inline="always")
def _box_bounds(tx, ty, tz, z_floor, c, i0, i1, j0, j1, k0, k1, intr, dist, has_dist, r_safe, curv, curv_dr):  # pragma: no cover
    """Bounds (ulo, uhi, vlo, vhi, zmin, ok) on the pixels and depths of the voxel centres of a box.

    The box is [i0, i1] x [j0, j1] x [k0, k1] (inclusive indices). A central projection maps it onto the
    convex hull of its 8 corners' images, so without distortion the corners' pixels, computed exactly as
    the per-voxel test computes them, bound every centre's pixel. (The earlier test bounded a block by a
    sphere, whose square footprint has 3-4 times the area of the corners' rectangle: with it the same
    box hierarchy carved walk in 17 ms instead of 10, squat in 36 instead of 28.) With distortion the
    corners bound the box in the normalised image plane, and a first-order Taylor expansion about that
    rectangle's centre plus the bound on the second derivatives (:func:`_curvature_tables`) bounds its
    pixels (sampling the rectangle's border at 32 points instead, as the sphere test did: 20 ms rather
    than 12 on walk_left_6cam_distorted). ok is False when the box comes nearer the camera's plane than
    ``z_floor`` (:func:`_depth_floors`), reaches beyond the radius where the distortion does not fold, or
    lies far off the image.
    """
    ulo, vlo, uhi, vhi, zmin = np.inf, np.inf, -np.inf, -np.inf, np.inf
    for ci in (i0, i1):
        for cj in (j0, j1):
            a0 = tx[c, ci, 0] + ty[c, cj, 0]
            a1 = tx[c, ci, 1] + ty[c, cj, 1]
            a2 = tx[c, ci, 2] + ty[c, cj, 2]
            for ck in (k0, k1):
                xc2 = a2 + tz[c, ck, 2]
                if not xc2 > z_floor[c]:
                    return 0.0, 0.0, 0.0, 0.0, 0.0, False
                xc0 = a0 + tz[c, ck, 0]
                xc1 = a1 + tz[c, ck, 1]
                if has_dist[c]:
                    u, v = xc0 / xc2, xc1 / xc2  # normalised image plane
                else:
                    u, v = _pixel(xc0, xc1, xc2, intr, dist, has_dist, c)
                ulo, uhi = min(ulo, u), max(uhi, u)
                vlo, vhi = min(vlo, v), max(vhi, v)
                zmin = min(zmin, xc2)
    if has_dist[c]:
        ex = max(abs(ulo), abs(uhi))
        ey = max(abs(vlo), abs(vhi))
        r_ex = np.sqrt(ex * ex + ey * ey)  # the farthest point of the rectangle from the optical axis
        if not r_ex <= r_safe[c]:
            return 0.0, 0.0, 0.0, 0.0, 0.0, False
        xm, ym = 0.5 * (ulo + uhi), 0.5 * (vlo + vhi)
        hx, hy = 0.5 * (uhi - ulo), 0.5 * (vhi - vlo)
        um, vm, jux, juy, jvx, jvy = _pixel_jacobian(xm, ym, intr, dist, c)
        b = min(int(r_ex / curv_dr[c]), curv.shape[1] - 1)
        q = 0.5 * (hx + hy) * (hx + hy)
        ru = abs(jux) * hx + abs(juy) * hy + curv[c, b, 0] * q
        rv = abs(jvx) * hx + abs(jvy) * hy + curv[c, b, 1] * q
        ulo, uhi, vlo, vhi = um - ru, um + ru, vm - rv, vm + rv
    if not (abs(ulo) < 1e6 and abs(uhi) < 1e6 and abs(vlo) < 1e6 and abs(vhi) < 1e6):
        return 0.0, 0.0, 0.0, 0.0, 0.0, False  # far off the image (or NaN): not worth bounding
    return ulo, uhi, vlo, vhi, zmin, True


@njit(cache=True, inline="always")
def _box_rects(ulo, uhi, vlo, vhi, zmin, intr, radius, c):  # pragma: no cover - numba
    """Inclusive pixel rectangles of a box with centre bounds from :func:`_box_bounds`: the one holding
    every centre's pixel, and the one holding every voxel's footprint (the same for centre carving)."""
    eps = 1e-6  # pixels: covers rounding differences between the bound's and the per-voxel arithmetic
    p0 = int(np.floor(ulo + 0.5 - eps))
    q0 = int(np.floor(vlo + 0.5 - eps))
    p1 = int(np.floor(uhi + 0.5 + eps))
    q1 = int(np.floor(vhi + 0.5 + eps))
    if radius == 0:
        return p0, q0, p1, q1, p0, q0, p1, q1
    r = max(intr[c, 0], intr[c, 3]) * radius / zmin * 1.1 + 0.5 + eps  # the largest footprint's half-width
    f0, g0 = int(np.floor(ulo - r + 0.5)), int(np.floor(vlo - r + 0.5))
    f1, g1 = int(np.floor(uhi + r + 0.5)), int(np.floor(vhi + r + 0.5))
    return p0, q0, p1, q1, f0, g0, f1, g1


@njit(cache=True, inline="always")
def _box_state(
    tx, ty, tz, z_floor, c, i0, i1, j0, j1, k0, k1, intr, dist, has_dist, r_safe, curv, curv_dr, integral, offsets, crop_sizes, sizes,
    radius,
):  # pragma: no cover
    """What camera c says about every voxel of a box: (state, fill).

    _MISS when the rectangle of the voxels' footprints lies in the image and holds no silhouette pixel,
    _UNSEEN when it lies wholly outside the image, _HIT when the rectangle of the centres' pixels lies in
    the image and holds only silhouette pixels; else _UNKNOWN with the rectangle's silhouette fraction
    (2.0 when it could not be bounded or straddles the image border), to order the cameras' tests.
    """
    ulo, uhi, vlo, vhi, zmin, ok = _box_bounds(tx, ty, tz, z_floor, c, i0, i1, j0, j1, k0, k1, intr, dist, has_dist, r_safe, curv, curv_dr)
    if not ok:
        return _UNKNOWN, 2.0
    p0, q0, p1, q1, f0, g0, f1, g1 = _box_rects(ulo, uhi, vlo, vhi, zmin, intr, radius, c)
    w, h = sizes[c, 0], sizes[c, 1]
    if f1 < 0 or g1 < 0 or f0 >= w or g0 >= h:
        return _UNSEEN, 0.0
    fill = 2.0
    s = 0
    if f0 >= 0 and g0 >= 0 and f1 < w and g1 < h:
        s = _rect_sum(integral, offsets, crop_sizes, c, f0, g0, f1, g1)
        if s == 0:
            return _MISS, 0.0
        fill = s / ((f1 - f0 + 1) * (g1 - g0 + 1))
    if p0 >= 0 and q0 >= 0 and p1 < w and q1 < h:  # (for centre carving the same rectangle as above)
        if radius > 0:
            s = _rect_sum(integral, offsets, crop_sizes, c, p0, q0, p1, q1)
        if s == (p1 - p0 + 1) * (q1 - q0 + 1):
            return _HIT, 1.0
    return _UNKNOWN, fill


@njit(cache=True)
def _grid_windows(tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, sizes, radius):  # pragma: no cover
    """Per camera, the image rectangle (u0, v0, u1, v1 inclusive) holding every pixel the per-voxel tests can
    read (the pixels of the voxel centres, or their footprints): the whole image where it cannot be bounded."""
    C = tx.shape[0]
    win = np.empty((C, 4), np.int64)
    for c in range(C):
        ulo, uhi, vlo, vhi, zmin, ok = _box_bounds(
            tx, ty, tz, z_floor, c, 0, tx.shape[1] - 1, 0, ty.shape[1] - 1, 0, tz.shape[1] - 1, intr, dist, has_dist, r_safe, curv, curv_dr
        )
        u0, v0, u1, v1 = 0, 0, sizes[c, 0] - 1, sizes[c, 1] - 1
        if ok:
            _, _, _, _, f0, g0, f1, g1 = _box_rects(ulo, uhi, vlo, vhi, zmin, intr, radius, c)
            u0, v0, u1, v1 = max(f0, u0), max(g0, v0), min(f1, u1), min(g1, v1)
        win[c, 0], win[c, 1], win[c, 2], win[c, 3] = u0, v0, u1, v1
    return win


@njit(cache=True, parallel=True)
def _carve_blocks(
    tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, masks, integral, offsets, crop_sizes, sizes, allowed_misses, radius,
    block, leaf, weight, partner,
):  # pragma: no cover
    """Carving decided a box at a time where the boxes' footprints allow, refined by halving.

    Every camera that says _MISS, _HIT or _UNSEEN for a box (:func:`_box_state`) decides all of its voxels at
    once. When the misses carve the box away, or no camera is undecided, the box is done; otherwise it is
    halved along each axis and the halves are tested again by the undecided cameras only, down to edge
    ``leaf``, where each voxel runs the per-voxel test (:func:`_carve_centres`, or :func:`_footprint_test`
    when ``radius`` > 0) for the undecided cameras: the result is the same as testing every voxel.
    Undecided cameras are tested in increasing order of their silhouette fraction on the box, the likeliest
    to miss first, as a voxel stops at its first miss (in camera order instead: walk 8.8 -> 9.8 ms, squat
    11.9 -> 13.4 ms). Edges measured at grid 256 (walk, squat, walk_left_6cam_distorted, run_4cam): boxes
    of 16, 8 and 4 tested, voxels of 2^3 boxes tested one by one; starting at 8 is 3-6 % slower, at 32
    the same; also testing 2^3 boxes (leaf 1) 10-12 % slower, not testing 4^3 boxes (leaf 4) 35-50 %.
    Per-voxel tests without the early exit (no unpredictable branch) were 20-27 % slower, camera-major
    loops over a leaf's voxels 5-13 %.
    """
    C = tx.shape[0]
    nx, ny, nz = tx.shape[1], ty.shape[1], tz.shape[1]
    bx, by, bz = (nx + block - 1) // block, (ny + block - 1) // block, (nz + block - 1) // block
    out = np.zeros((nx, ny, nz), np.bool_)
    levels = 0
    e = block
    while e > leaf:
        e = (e + 1) // 2
        levels += 1
    cap = 7 * levels + 1  # a depth-first stack holds at most 7 siblings per level plus one
    for col in prange(bx * by):
        bi = col // by
        bj = col % by
        box = np.empty((cap, 7), np.int64)  # i0, i1, j0, j1, k0, k1 (exclusive ends), nominal edge
        cams = np.empty((cap, C), np.int64)  # the undecided cameras, in test order
        ncam = np.empty(cap, np.int64)
        hits = np.empty(cap, np.int64)
        misses = np.empty(cap, np.int64)
        order = np.empty(C, np.int64)
        fill = np.empty(C)
        row = np.empty((C, 3))
        for bk in range(bz):
            box[0, 0], box[0, 1] = bi * block, min(bi * block + block, nx)
            box[0, 2], box[0, 3] = bj * block, min(bj * block + block, ny)
            box[0, 4], box[0, 5] = bk * block, min(bk * block + block, nz)
            box[0, 6] = block
            for c in range(C):
                cams[0, c] = c
            ncam[0], hits[0], misses[0] = C, 0, 0
            top = 1
            while top > 0:
                top -= 1
                i0, i1, j0, j1, k0, k1, e = box[top, 0], box[top, 1], box[top, 2], box[top, 3], box[top, 4], box[top, 5], box[top, 6]
                h, m, n = hits[top], misses[top], 0
                if e <= leaf:
                    n = ncam[top]
                    for q in range(n):
                        order[q] = cams[top, q]
                else:
                    known = 0  # bit c: camera c's partner hit, so c hits too (not tested)
                    for q in range(ncam[top]):
                        c = cams[top, q]
                        if (known >> c) & 1:
                            h += 1
                            continue
                        state, f = _box_state(
                            tx, ty, tz, z_floor, c, i0, i1 - 1, j0, j1 - 1, k0, k1 - 1, intr, dist, has_dist, r_safe, curv, curv_dr,
                            integral, offsets, crop_sizes, sizes, radius,
                        )
                        if state == _MISS:
                            m += weight[c]
                            if m > allowed_misses:
                                break
                        elif state == _HIT:
                            h += 1
                            if partner[c] >= 0:
                                known |= 1 << partner[c]
                        elif state == _UNKNOWN:
                            p = n  # insertion by increasing silhouette fraction
                            while p > 0 and fill[p - 1] > f:
                                fill[p] = fill[p - 1]
                                order[p] = order[p - 1]
                                p -= 1
                            fill[p] = f
                            order[p] = c
                            n += 1
                    if m > allowed_misses:
                        continue  # carved away
                    if n == 0:
                        if h >= 2:
                            out[i0:i1, j0:j1, k0:k1] = True
                        continue
                    he = (e + 1) // 2
                    for ci in range(i0, i1, he):
                        for cj in range(j0, j1, he):
                            for ck in range(k0, k1, he):
                                box[top, 0], box[top, 1] = ci, min(ci + he, i1)
                                box[top, 2], box[top, 3] = cj, min(cj + he, j1)
                                box[top, 4], box[top, 5] = ck, min(ck + he, k1)
                                box[top, 6] = he
                                for q in range(n):
                                    cams[top, q] = order[q]
                                ncam[top], hits[top], misses[top] = n, h, m
                                top += 1
                    continue
                for i in range(i0, i1):
                    for j in range(j0, j1):
                        for q in range(n):  # the first two sums of each voxel's camera coordinates, per row
                            c = order[q]
                            row[q, 0] = tx[c, i, 0] + ty[c, j, 0]
                            row[q, 1] = tx[c, i, 1] + ty[c, j, 1]
                            row[q, 2] = tx[c, i, 2] + ty[c, j, 2]
                        for k in range(k0, k1):
                            vm = m
                            vh = h
                            known = 0
                            for q in range(n):
                                c = order[q]
                                if (known >> c) & 1:
                                    vh += 1
                                    continue
                                xc0 = row[q, 0] + tz[c, k, 0]
                                xc1 = row[q, 1] + tz[c, k, 1]
                                xc2 = row[q, 2] + tz[c, k, 2]
                                if radius > 0:
                                    t = _footprint_test(
                                        xc0, xc1, xc2, intr, dist, has_dist, integral, offsets, crop_sizes, sizes, radius, c
                                    )
                                else:
                                    t = _centre_test(xc0, xc1, xc2, intr, dist, has_dist, masks, offsets, crop_sizes, sizes, c)
                                if t == _HIT:
                                    vh += 1
                                    if partner[c] >= 0:
                                        known |= 1 << partner[c]
                                    continue
                                if t == _UNSEEN:
                                    continue
                                vm += weight[c]
                                if vm > allowed_misses:
                                    break
                            out[i, j, k] = vm <= allowed_misses and vh >= 2
    return out


@njit(cache=True, inline="always")
def _box_state_levels(
    tx, ty, tz, z_floor, c, i0, i1, j0, j1, k0, k1, intr, dist, has_dist, r_safe, curv, curv_dr, integral, offsets, crop_sizes, sizes
):  # pragma: no cover
    """What camera c's strict and loose silhouettes say about every voxel centre of a box, from one bound of its pixels: (strict state, loose state, fill), each state as :func:`_box_state`'s,
    fill the loose silhouette's fraction of the rectangle (2.0 when unbounded or on the image border)."""
    ulo, uhi, vlo, vhi, zmin, ok = _box_bounds(tx, ty, tz, z_floor, c, i0, i1, j0, j1, k0, k1, intr, dist, has_dist, r_safe, curv, curv_dr)
    if not ok:
        return _UNKNOWN, _UNKNOWN, 2.0
    p0, q0, p1, q1, _, _, _, _ = _box_rects(ulo, uhi, vlo, vhi, zmin, intr, 0.0, c)
    w, h = sizes[c, 0], sizes[c, 1]
    if p1 < 0 or q1 < 0 or p0 >= w or q0 >= h:
        return _UNSEEN, _UNSEEN, 0.0
    if p0 < 0 or q0 < 0 or p1 >= w or q1 >= h:
        return _UNKNOWN, _UNKNOWN, 2.0
    area = (p1 - p0 + 1) * (q1 - q0 + 1)
    s_loose = _rect_sum(integral[:, 1], offsets, crop_sizes, c, p0, q0, p1, q1)
    s_strict = _rect_sum(integral[:, 0], offsets, crop_sizes, c, p0, q0, p1, q1)
    strict = _MISS if s_strict == 0 else (_HIT if s_strict == area else _UNKNOWN)
    loose = _MISS if s_loose == 0 else (_HIT if s_loose == area else _UNKNOWN)
    return strict, loose, s_loose / area


@njit(cache=True, parallel=True)
def _carve_blocks_levels(
    tx, ty, tz, z_floor, intr, dist, has_dist, r_safe, curv, curv_dr, levels, integral, offsets, crop_sizes, sizes, tolerance, block, leaf
):  # pragma: no cover
    """:func:`_carve_blocks` for 2-level masks (code ``2 * strict + loose``; see :func:`_stack_levels`), by voxel centres.

    Each camera counts as two silhouettes, as in :func:`_carve_weighted`: leaving its strict one (level < 2)
    is a miss of weight 1, leaving its loose one (level 0) a miss of weight ``tolerance + 1``, and each holds
    a hit; a voxel survives with at most ``tolerance`` weighted misses and at least two hits. A camera is
    bounded once per box and looked up once per voxel. Where a box decides only one of a camera's two
    silhouettes (strict all missed, or loose all held), the camera stays undecided in a mode that counts
    only the other: ``mode`` 0 both, 1 the loose only, 2 the strict only (tables ``dh``, ``dm`` by mode and level).
    """
    C = tx.shape[0]
    nx, ny, nz = tx.shape[1], ty.shape[1], tz.shape[1]
    bx, by, bz = (nx + block - 1) // block, (ny + block - 1) // block, (nz + block - 1) // block
    out = np.zeros((nx, ny, nz), np.bool_)
    dh = np.zeros((3, 4), np.int64)  # by mode and code: the hits and the weighted misses of a voxel
    dm = np.zeros((3, 4), np.int64)
    for code in range(4):
        st, lo = code >> 1, code & 1
        dh[0, code], dm[0, code] = st + lo, (1 - st) + (1 - lo) * (tolerance + 1)
        dh[1, code], dm[1, code] = lo, (1 - lo) * (tolerance + 1)
        dh[2, code], dm[2, code] = st, 1 - st
    nlev = 0
    e = block
    while e > leaf:
        e = (e + 1) // 2
        nlev += 1
    cap = 7 * nlev + 1
    for col in prange(bx * by):
        bi = col // by
        bj = col % by
        box = np.empty((cap, 7), np.int64)
        cams = np.empty((cap, C), np.int64)
        modes = np.empty((cap, C), np.int64)
        ncam = np.empty(cap, np.int64)
        hits = np.empty(cap, np.int64)
        misses = np.empty(cap, np.int64)
        order = np.empty(C, np.int64)
        omode = np.empty(C, np.int64)
        fill = np.empty(C)
        row = np.empty((C, 3))
        for bk in range(bz):
            box[0, 0], box[0, 1] = bi * block, min(bi * block + block, nx)
            box[0, 2], box[0, 3] = bj * block, min(bj * block + block, ny)
            box[0, 4], box[0, 5] = bk * block, min(bk * block + block, nz)
            box[0, 6] = block
            for c in range(C):
                cams[0, c] = c
                modes[0, c] = 0
            ncam[0], hits[0], misses[0] = C, 0, 0
            top = 1
            while top > 0:
                top -= 1
                i0, i1, j0, j1, k0, k1, e = box[top, 0], box[top, 1], box[top, 2], box[top, 3], box[top, 4], box[top, 5], box[top, 6]
                h, m, n = hits[top], misses[top], 0
                if e <= leaf:
                    n = ncam[top]
                    for q in range(n):
                        order[q] = cams[top, q]
                        omode[q] = modes[top, q]
                else:
                    for q in range(ncam[top]):
                        c = cams[top, q]
                        md = modes[top, q]
                        s_st, l_st, f = _box_state_levels(
                            tx, ty, tz, z_floor, c, i0, i1 - 1, j0, j1 - 1, k0, k1 - 1, intr, dist, has_dist, r_safe, curv, curv_dr,
                            integral, offsets, crop_sizes, sizes,
                        )
                        if s_st == _UNSEEN:
                            continue
                        if md == 1:
                            s_st = _DECIDED  # decided by a larger box: not counted again
                        elif md == 2:
                            l_st = _DECIDED
                        if s_st == _MISS:
                            m += 1
                        elif s_st == _HIT:
                            h += 1
                        if l_st == _MISS:
                            m += tolerance + 1
                        elif l_st == _HIT:
                            h += 1
                        if m > tolerance:
                            break
                        nm = -1  # what is left undecided
                        if s_st == _UNKNOWN and l_st == _UNKNOWN:
                            nm = 0
                        elif l_st == _UNKNOWN:
                            nm = 1
                        elif s_st == _UNKNOWN:
                            nm = 2
                            f += 1.0  # a strict miss alone weighs less: test it later
                        if nm >= 0:
                            p = n  # insertion by increasing silhouette fraction
                            while p > 0 and fill[p - 1] > f:
                                fill[p] = fill[p - 1]
                                order[p] = order[p - 1]
                                omode[p] = omode[p - 1]
                                p -= 1
                            fill[p] = f
                            order[p] = c
                            omode[p] = nm
                            n += 1
                    if m > tolerance:
                        continue
                    if n == 0:
                        if h >= 2:
                            out[i0:i1, j0:j1, k0:k1] = True
                        continue
                    he = (e + 1) // 2
                    for ci in range(i0, i1, he):
                        for cj in range(j0, j1, he):
                            for ck in range(k0, k1, he):
                                box[top, 0], box[top, 1] = ci, min(ci + he, i1)
                                box[top, 2], box[top, 3] = cj, min(cj + he, j1)
                                box[top, 4], box[top, 5] = ck, min(ck + he, k1)
                                box[top, 6] = he
                                for q in range(n):
                                    cams[top, q] = order[q]
                                    modes[top, q] = omode[q]
                                ncam[top], hits[top], misses[top] = n, h, m
                                top += 1
                    continue
                for i in range(i0, i1):
                    for j in range(j0, j1):
                        for q in range(n):
                            c = order[q]
                            row[q, 0] = tx[c, i, 0] + ty[c, j, 0]
                            row[q, 1] = tx[c, i, 1] + ty[c, j, 1]
                            row[q, 2] = tx[c, i, 2] + ty[c, j, 2]
                        for k in range(k0, k1):
                            vm = m
                            vh = h
                            for q in range(n):
                                c = order[q]
                                xc2 = row[q, 2] + tz[c, k, 2]
                                if xc2 <= 0:
                                    continue
                                u, v = _pixel(row[q, 0] + tz[c, k, 0], row[q, 1] + tz[c, k, 1], xc2, intr, dist, has_dist, c)
                                ui = int(np.floor(u + 0.5))
                                vi = int(np.floor(v + 0.5))
                                if ui < 0 or vi < 0 or ui >= sizes[c, 0] or vi >= sizes[c, 1]:
                                    continue
                                x = ui - offsets[c, 0]
                                y = vi - offsets[c, 1]
                                lv = 0
                                if x >= 0 and y >= 0 and x < crop_sizes[c, 0] and y < crop_sizes[c, 1]:
                                    lv = levels[c, y, x]
                                vh += dh[omode[q], lv]
                                vm += dm[omode[q], lv]
                                if vm > tolerance:
                                    break
                            out[i, j, k] = vm <= tolerance and vh >= 2
    return out


def visual_hull(
    cameras: CameraGroup,
    masks: list[np.ndarray],
    *,
    grid_height: int = DEFAULT_GRID_HEIGHT,
    min_views: int | None = None,
    conservative: bool = False,
    margin_voxels: int = 2,
    close_voxels: float = 1.0,
    closed_px: Sequence[int] | None = None,
    rects: Sequence[tuple[int, int, int, int]] | None = None,
    loose: Sequence[np.ndarray] | None = None,
    loose_rects: Sequence[tuple[int, int, int, int]] | None = None,
    tolerance: int = 1,
) -> Volume:
    """The visual hull of one frame on the adaptive grid of section 4.1 of the reference method.

    The grid covers the frustum-intersection bounding box (:func:`hullpose.hull.volume.bounding_box`) plus
    ``margin_voxels``; its longest side has ``grid_height`` voxels. Before carving, each silhouette is
    closed (:func:`hullpose.hull.silhouettes.close_gaps`) with a radius of ``close_voxels`` voxels as seen by
    that camera at the person's distance: cracks narrower than a voxel cannot be represented on the grid,
    and carved in they would cut spurious tunnels through the hull. A mask that ``closed_px`` says was
    closed at least that wide already (by a disk, or an octagon around one) is not closed again: a
    closing by a wider disk contains the closing by a narrower one (for digital disks, up to a few
    boundary pixels). ``rects``: the masks' bounding rectangles, if known already.

    ``loose``: per camera the pixels that are not confidently background (``masks`` then holds the
    confident person, and must lie inside ``loose``): the hull is then :func:`carve_fused`'s, which lets up
    to ``tolerance`` cameras be merely unsure about a voxel (``min_views`` does not apply), and the box is
    :func:`hullpose.hull.volume.bounding_box_fused`'s (an unsure camera must not cut it). ``loose_rects``:
    the loose silhouettes' bounding rectangles.

    Raises
    ------
    ReconstructionError
        No usable bounding box, or an empty hull (the silhouettes do not agree on any voxel).
    """
    if loose is not None:
        tol = min(tolerance, max(len(cameras) - 2, 0))
        box = bounding_box_fused(
            cameras, list(masks), list(loose), tolerance=tol, rects=None if rects is None else list(rects),
            loose_rects=None if loose_rects is None else list(loose_rects),
        )  # fmt: skip
    else:
        box = bounding_box(cameras, masks, rects=None if rects is None else list(rects))
    ext = (box.hi - box.lo).max()
    pad = ext / grid_height * margin_voxels
    origin, voxel, shape = grid_for_box(box.lo - pad, box.hi + pad, grid_height + 2 * margin_voxels)
    centre = (box.lo + box.hi) / 2
    done = list(closed_px) if closed_px is not None else [0] * len(masks)
    radii = [int(round(close_voxels * max(cam.K[0, 0], cam.K[1, 1]) * voxel / np.linalg.norm(cam.center - centre))) for cam in cameras]
    if close_voxels <= 0:
        radii = [0] * len(cameras)
    if loose is not None and not conservative:  # closed on the rectangles only, into one 3-level mask per camera
        strict_crops = [
            close_gaps_crop(m, 0 if done[i] >= radii[i] else radii[i], None if rects is None else rects[i]) for i, m in enumerate(masks)
        ]
        loose_crops = [close_gaps_crop(m, radii[i], None if loose_rects is None else loose_rects[i]) for i, m in enumerate(loose)]
        levels = _stack_levels(strict_crops, loose_crops)
        occ = _carve_levels(list(cameras), list(masks), list(loose), origin, voxel, shape, tol, levels)
    else:
        if close_voxels > 0:
            masks = [m if done[i] >= radii[i] else close_gaps(m, radii[i], None if rects is None else rects[i]) for i, m in enumerate(masks)]
            if loose is not None:  # a closing is increasing: strict stays inside loose
                loose = [close_gaps(m, radii[i], None if loose_rects is None else loose_rects[i]) for i, m in enumerate(loose)]
        if loose is not None:
            occ = carve_fused(cameras, masks, loose, origin, voxel, shape, tolerance=tol, conservative=conservative)
        else:
            occ = carve(cameras, masks, origin, voxel, shape, min_views=min_views, conservative=conservative)
    if not occ.any():
        raise ReconstructionError("the visual hull is empty: the silhouettes do not agree on any voxel (check calibration and masks)")
    return Volume(occ, origin, voxel, {"box_notes": box.notes, "cameras_used": box.used})
