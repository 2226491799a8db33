"""Shape-from-silhouette: carve the visual hull out of a voxel grid.

A voxel is kept when its centre projects inside the silhouette of every camera (lens distortion
applied). A voxel that projects outside a camera's image is not carved by that camera (it was not
seen), but it must be inside at least two silhouettes. Options: keep voxels that fall outside at most
``N - min_views`` silhouettes (to survive one bad mask), and a conservative test of the voxel's
projected footprint instead of its centre.

Speed: world-to-camera coordinates are affine in the voxel indices, so each camera's contribution
along each grid axis is tabulated once and a voxel's camera coordinates are three additions; cameras
are tested in turn and a voxel stops at its first miss, so most empty voxels cost one or two
projections. The kernel is numba-parallel over the first grid axis.
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit, prange

from hullpose.cameras import CameraGroup
from hullpose.errors import ReconstructionError
from hullpose.silhouettes import close_gaps
from hullpose.volume import DEFAULT_GRID_HEIGHT, Volume, bounding_box, grid_for_box


def _crop_masks(masks: list[np.ndarray], margin: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each silhouette cropped to its bounding rectangle (plus ``margin``), zero-padded into one stack.

    Outside its crop a mask is all background, so the kernels only ever read (and the summed-area
    tables only ever cover) the crops: a person fills a few percent of a studio frame.

    Returns the (C, h, w) uint8 stack, the crops' offsets (C, 2) as (x, y) and the crops' sizes (C, 2) as (w, h).
    """
    crops, offsets, shapes = [], [], []
    for m in masks:
        m8 = np.ascontiguousarray(m, dtype=bool).view(np.uint8)
        x, y, w, h = cv2.boundingRect(m8)
        if w == 0 or h == 0:
            crops.append(np.zeros((1, 1), np.uint8))
            offsets.append((0, 0))
            shapes.append((1, 1))
            continue
        x0, y0 = max(x - margin, 0), max(y - margin, 0)
        x1, y1 = min(x + w + margin, m8.shape[1]), min(y + h + margin, m8.shape[0])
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


def carve(
    cameras: CameraGroup,
    masks: list[np.ndarray],
    origin: np.ndarray,
    voxel_size: float,
    shape: tuple[int, int, int],
    *,
    min_views: int | None = None,
    conservative: bool = False,
    block: int = 8,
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
        Edge of the voxel blocks decided at once where their whole footprint is inside or outside a
        silhouette (1 = test every voxel); the result does not depend on it.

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
    stack, offsets, crop_sizes = _crop_masks(masks)
    sizes = np.array([[m.shape[1], m.shape[0]] for m in masks], np.int64)
    intr = np.array([[c.K[0, 0], c.K[0, 1], c.K[0, 2], c.K[1, 1], c.K[1, 2]] for c in cameras])
    dist = np.array([c.dist for c in cameras])
    has_dist = np.array([c.has_distortion for c in cameras])
    tx, ty, tz = _axis_tables(cameras, np.asarray(origin, float), float(voxel_size), tuple(shape))
    allowed_misses = C - min_views
    integral = _integral_images(stack)
    if conservative:
        radius = float(voxel_size) * np.sqrt(3) / 2
        return _carve_footprint(tx, ty, tz, intr, dist, has_dist, integral, offsets, crop_sizes, sizes, allowed_misses, radius)
    if block <= 1:
        return _carve_centres(tx, ty, tz, intr, dist, has_dist, stack, offsets, crop_sizes, sizes, allowed_misses)
    block_radius = float(voxel_size) * block * np.sqrt(3) / 2
    r_safe = np.array([_monotonic_radius(c.dist) if c.has_distortion else np.inf for c in cameras])
    return _carve_blocks(
        tx, ty, tz, intr, dist, has_dist, r_safe, stack, integral, offsets, crop_sizes, sizes, allowed_misses, block,
        block_radius,
    )


def _monotonic_radius(dist: np.ndarray, r_max: float = 4.0, n: int = 4000) -> float:
    """Normalised radius up to which the radial distortion ``r -> r * radial(r^2)`` is increasing.

    Inside it the distortion maps a square of the normalised image plane onto a region bounded by the image
    of the square's border, so the border's samples bound the region; beyond it (a fold) nothing is assumed.
    """
    k1, k2, _, _, k3, k4, k5, k6 = np.asarray(dist, float)
    r = np.linspace(0.0, r_max, n)
    r2 = r * r
    den = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    rd = r * (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / np.where(den > 0, den, np.nan)
    bad = ~(np.diff(rd) > 0) | ~np.isfinite(rd[1:])
    return float(r[np.argmax(bad)] * 0.95) if bad.any() else r_max


def _integral_images(stack: np.ndarray) -> np.ndarray:
    """Summed-area tables (C, H+1, W+1) of the masks, for O(1) pixel counts in a rectangle."""
    integral = np.zeros((stack.shape[0], stack.shape[1] + 1, stack.shape[2] + 1), np.int32)
    for c in range(stack.shape[0]):
        integral[c] = cv2.integral(stack[c])
    return integral


@njit(cache=True, inline="always")
def _pixel(xc0, xc1, xc2, intr, dist, has_dist, c):  # pragma: no cover - numba
    """Camera coordinates to (distorted) pixel coordinates with OpenCV's rational model."""
    x = xc0 / xc2
    y = xc1 / xc2
    if has_dist[c]:
        k1, k2, p1, p2, k3, k4, k5, k6 = dist[c, 0], dist[c, 1], dist[c, 2], dist[c, 3], dist[c, 4], dist[c, 5], dist[c, 6], dist[c, 7]
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x, y = xd, yd
    u = intr[c, 0] * x + intr[c, 1] * y + intr[c, 2]
    v = intr[c, 3] * y + intr[c, 4]
    return u, v


@njit(cache=True)
def _sphere_footprint(xc0, xc1, xc2, rho, intr, dist, has_dist, r_safe, c):  # pragma: no cover - numba
    """Inclusive pixel rectangle holding the nearest pixel of every point of a ball, or ok = False.

    The ball has centre ``xc`` (camera coordinates) and radius ``rho``. In the normalised image plane every
    point of the ball lies within ``rho |xc| / (z (z - rho))`` of the centre's projection on each axis (the
    bound grows off the optical axis, as the ball's image stretches radially). Without distortion that
    square maps to pixels affinely; with distortion the square's border is sampled and the bounds widened
    by 2 %, inside the radius where the distortion does not fold. ok is False when the ball reaches
    behind the camera or beyond that radius.
    """
    zmin = xc2 - rho
    if zmin <= 0:
        return 0, 0, -1, -1, False
    x = xc0 / xc2
    y = xc1 / xc2
    delta = rho * np.sqrt(xc0 * xc0 + xc1 * xc1 + xc2 * xc2) / (xc2 * zmin)
    if not has_dist[c]:
        u = intr[c, 0] * x + intr[c, 1] * y + intr[c, 2]
        v = intr[c, 3] * y + intr[c, 4]
        ru = (intr[c, 0] + abs(intr[c, 1])) * delta
        rv = intr[c, 3] * delta
        ulo, uhi, vlo, vhi = u - ru, u + ru, v - rv, v + rv
    else:
        ex = abs(x) + delta
        ey = abs(y) + delta
        if ex * ex + ey * ey > r_safe[c] * r_safe[c]:
            return 0, 0, -1, -1, False
        ulo, vlo = np.inf, np.inf
        uhi, vhi = -np.inf, -np.inf
        n = 8
        for s in range(n):
            a = -1.0 + 2.0 * s / n
            for side in range(4):
                if side == 0:
                    px, py = x + a * delta, y - delta
                elif side == 1:
                    px, py = x + delta, y + a * delta
                elif side == 2:
                    px, py = x - a * delta, y + delta
                else:
                    px, py = x - delta, y - a * delta
                u, v = _pixel(px, py, 1.0, intr, dist, has_dist, c)
                ulo, uhi = min(ulo, u), max(uhi, u)
                vlo, vhi = min(vlo, v), max(vhi, v)
        pad = 0.02 * max(uhi - ulo, vhi - vlo)
        ulo, uhi, vlo, vhi = ulo - pad, uhi + pad, vlo - pad, vhi + pad
    # a point at pixel u has its nearest pixel at floor(u + 0.5); one more pixel against rounding
    return (
        int(np.floor(ulo + 0.5)) - 1,
        int(np.floor(vlo + 0.5)) - 1,
        int(np.floor(uhi + 0.5)) + 1,
        int(np.floor(vhi + 0.5)) + 1,
        True,
    )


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


@njit(cache=True, parallel=True)
def _carve_centres(tx, ty, tz, intr, dist, has_dist, masks, offsets, crop_sizes, sizes, allowed_misses):  # pragma: no cover - numba
    C = tx.shape[0]
    nx, ny, nz = tx.shape[1], ty.shape[1], tz.shape[1]
    out = np.zeros((nx, ny, nz), np.bool_)
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                misses = 0
                hits = 0
                for c in range(C):
                    xc2 = tx[c, i, 2] + ty[c, j, 2] + tz[c, k, 2]
                    if xc2 <= 0:
                        continue  # behind this camera: not seen
                    xc0 = tx[c, i, 0] + ty[c, j, 0] + tz[c, k, 0]
                    xc1 = tx[c, i, 1] + ty[c, j, 1] + tz[c, k, 1]
                    u, v = _pixel(xc0, xc1, xc2, intr, dist, has_dist, c)
                    ui = int(np.floor(u + 0.5))
                    vi = int(np.floor(v + 0.5))
                    if ui < 0 or vi < 0 or ui >= sizes[c, 0] or vi >= sizes[c, 1]:
                        continue  # outside this image: not seen
                    if _mask_at(masks, offsets, crop_sizes, c, ui, vi):
                        hits += 1
                    else:
                        misses += 1
                        if misses > allowed_misses:
                            break
                out[i, j, k] = misses <= allowed_misses and hits >= 2
    return out


@njit(cache=True, parallel=True)
def _carve_footprint(tx, ty, tz, intr, dist, has_dist, integral, offsets, crop_sizes, sizes, allowed_misses, radius):  # pragma: no cover
    C = tx.shape[0]
    nx, ny, nz = tx.shape[1], ty.shape[1], tz.shape[1]
    out = np.zeros((nx, ny, nz), np.bool_)
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                misses = 0
                hits = 0
                for c in range(C):
                    xc2 = tx[c, i, 2] + ty[c, j, 2] + tz[c, k, 2]
                    if xc2 <= 0:
                        continue
                    xc0 = tx[c, i, 0] + ty[c, j, 0] + tz[c, k, 0]
                    xc1 = tx[c, i, 1] + ty[c, j, 1] + tz[c, k, 1]
                    u, v = _pixel(xc0, xc1, xc2, intr, dist, has_dist, c)
                    r = max(intr[c, 0], intr[c, 3]) * radius / xc2 * 1.1 + 0.5  # 10 % slack for distortion
                    fu0 = int(np.floor(u - r + 0.5))
                    fv0 = int(np.floor(v - r + 0.5))
                    fu1 = int(np.floor(u + r + 0.5))
                    fv1 = int(np.floor(v + r + 0.5))
                    u0, v0 = max(fu0, 0), max(fv0, 0)
                    u1, v1 = min(fu1, sizes[c, 0] - 1), min(fv1, sizes[c, 1] - 1)
                    if u0 > u1 or v0 > v1:
                        continue  # footprint entirely outside the image: not seen
                    s = _rect_sum(integral, offsets, crop_sizes, c, u0, v0, u1, v1)
                    if s > 0:
                        hits += 1
                    elif u0 != fu0 or v0 != fv0 or u1 != fu1 or v1 != fv1:
                        continue  # partly outside the image and empty inside it: not (wholly) seen, not carved
                    else:
                        misses += 1
                        if misses > allowed_misses:
                            break
                out[i, j, k] = misses <= allowed_misses and hits >= 2
    return out


@njit(cache=True, parallel=True)
def _carve_blocks(
    tx, ty, tz, intr, dist, has_dist, r_safe, masks, integral, offsets, crop_sizes, sizes, allowed_misses, block,
    block_radius,
):  # pragma: no cover
    """Centre carving, decided a block of ``block``³ voxels at a time where the block's footprint allows.

    Each block is bounded by a sphere whose projection lies in a square footprint; if that square holds no
    silhouette pixel (and lies in the image), every voxel of the block misses; if it holds only silhouette
    pixels, every voxel hits. Only blocks with mixed footprints are carved voxel by voxel, with exactly the
    per-voxel test of :func:`_carve_centres`, so the result is the same.
    """
    C = tx.shape[0]
    nx, ny, nz = tx.shape[1], ty.shape[1], tz.shape[1]
    bx, by, bz = (nx + block - 1) // block, (ny + block - 1) // block, (nz + block - 1) // block
    out = np.zeros((nx, ny, nz), np.bool_)
    half = (block - 1) / 2.0
    for b in prange(bx * by * bz):
        bi = b // (by * bz)
        bj = (b // bz) % by
        bk = b % bz
        i0, j0, k0 = bi * block, bj * block, bk * block
        i1, j1, k1 = min(i0 + block, nx), min(j0 + block, ny), min(k0 + block, nz)
        # block centre in camera coordinates: interpolate the axis tables (they are affine in the index)
        ci, cj, ck = i0 + half, j0 + half, k0 + half
        misses = 0
        full = 0
        mixed = False
        for c in range(C):
            xc = np.empty(3)
            for a in range(3):
                sx = tx[c, 1, a] - tx[c, 0, a] if nx > 1 else 0.0
                sy = ty[c, 1, a] - ty[c, 0, a] if ny > 1 else 0.0
                sz = tz[c, 1, a] - tz[c, 0, a] if nz > 1 else 0.0
                xc[a] = tx[c, 0, a] + sx * ci + ty[c, 0, a] + sy * cj + tz[c, 0, a] + sz * ck
            u0, v0, u1, v1, ok = _sphere_footprint(xc[0], xc[1], xc[2], block_radius, intr, dist, has_dist, r_safe, c)
            if not ok:
                mixed = True  # block reaches behind the camera or into a distortion fold: decide per voxel
                continue
            inside_image = u0 >= 0 and v0 >= 0 and u1 < sizes[c, 0] and v1 < sizes[c, 1]
            if not inside_image:
                mixed = True
                continue
            s = _rect_sum(integral, offsets, crop_sizes, c, u0, v0, u1, v1)
            if s == 0:
                misses += 1
                if misses > allowed_misses:
                    break
            elif s == (u1 - u0 + 1) * (v1 - v0 + 1):
                full += 1
            else:
                mixed = True
        if misses > allowed_misses:
            continue  # the whole block is carved away
        if not mixed and full >= 2:
            for i in range(i0, i1):
                for j in range(j0, j1):
                    for k in range(k0, k1):
                        out[i, j, k] = True
            continue
        for i in range(i0, i1):
            for j in range(j0, j1):
                for k in range(k0, k1):
                    m = 0
                    hits = 0
                    for c in range(C):
                        xc2 = tx[c, i, 2] + ty[c, j, 2] + tz[c, k, 2]
                        if xc2 <= 0:
                            continue
                        xc0 = tx[c, i, 0] + ty[c, j, 0] + tz[c, k, 0]
                        xc1 = tx[c, i, 1] + ty[c, j, 1] + tz[c, k, 1]
                        u, v = _pixel(xc0, xc1, xc2, intr, dist, has_dist, c)
                        ui = int(np.floor(u + 0.5))
                        vi = int(np.floor(v + 0.5))
                        if ui < 0 or vi < 0 or ui >= sizes[c, 0] or vi >= sizes[c, 1]:
                            continue
                        if _mask_at(masks, offsets, crop_sizes, c, ui, vi):
                            hits += 1
                        else:
                            m += 1
                            if m > allowed_misses:
                                break
                    out[i, j, k] = m <= allowed_misses and hits >= 2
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
) -> Volume:
    """The visual hull of one frame on the adaptive grid of section 4.1 of the reference method.

    The grid covers the frustum-intersection bounding box (:func:`hullpose.volume.bounding_box`) plus
    ``margin_voxels``; its longest side has ``grid_height`` voxels. Before carving, each silhouette is
    closed (:func:`hullpose.silhouettes.close_gaps`) with a radius of ``close_voxels`` voxels as seen by
    that camera at the person's distance: cracks narrower than a voxel cannot be represented on the grid,
    and carved in they would cut spurious tunnels through the hull.

    Raises
    ------
    ReconstructionError
        No usable bounding box, or an empty hull (the silhouettes do not agree on any voxel).
    """
    box = bounding_box(cameras, masks)
    ext = (box.hi - box.lo).max()
    pad = ext / grid_height * margin_voxels
    origin, voxel, shape = grid_for_box(box.lo - pad, box.hi + pad, grid_height + 2 * margin_voxels)
    if close_voxels > 0:
        centre = (box.lo + box.hi) / 2
        masks = [
            close_gaps(m, int(round(close_voxels * max(cam.K[0, 0], cam.K[1, 1]) * voxel / np.linalg.norm(cam.center - centre))))
            for cam, m in zip(cameras, masks)
        ]
    occ = carve(cameras, masks, origin, voxel, shape, min_views=min_views, conservative=conservative)
    if not occ.any():
        raise ReconstructionError("the visual hull is empty: the silhouettes do not agree on any voxel (check calibration and masks)")
    return Volume(occ, origin, voxel, {"box_notes": box.notes, "cameras_used": box.used})
