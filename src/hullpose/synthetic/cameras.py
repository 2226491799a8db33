"""Calibrated cameras on a ring around the person, and the inverse of their lens model for the ray caster."""

from __future__ import annotations

import math
from typing import Sequence

import cv2
import numpy as np
from numba import njit

from hullpose.io.cameras import Camera, distort_normalized
from hullpose.io.cameras import look_at as _look_at


# --- the ring ---------------------------------------------------------------------------------------------------
def _fit_focal(eye, R, t, size, dist, target_xy, margin_px) -> float:
    """Largest focal length (px) at which a 1 m radius, 2.1 m tall cylinder around the target fits the image."""
    w, h = size
    cx, cy = (w - 1) / 2, (h - 1) / 2
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    pts = [np.stack([target_xy[0] + np.cos(ang), target_xy[1] + np.sin(ang), np.full_like(ang, z)], 1) for z in (0.0, 1.05, 2.1)]
    pc = np.concatenate(pts) @ R.T + t
    if np.any(pc[:, 2] <= 0.05):
        raise ValueError("the capture volume reaches behind a camera; increase the ring radius")
    xn, yn = pc[:, 0] / pc[:, 2], pc[:, 1] / pc[:, 2]
    f = min((cx - margin_px) / max(-xn.min(), 1e-9), (w - 1 - margin_px - cx) / max(xn.max(), 1e-9),
            (cy - margin_px) / max(-yn.min(), 1e-9), (h - 1 - margin_px - cy) / max(yn.max(), 1e-9))  # fmt: skip
    for _ in range(100):  # lens distortion can push points outwards: shrink until everything fits
        xd, yd = distort_normalized(xn, yn, dist)
        u, v = f * xd + cx, f * yd + cy
        if u.min() >= margin_px and v.min() >= margin_px and u.max() <= w - 1 - margin_px and v.max() <= h - 1 - margin_px:
            break
        f *= 0.97
    return float(f)


def _distortion_vector(distortion: float | Sequence[float] | None) -> np.ndarray:
    """An OpenCV distortion vector from ``None`` (none), a ``k1`` or a vector."""
    if distortion is None:
        return np.zeros(5)
    if np.ndim(distortion) == 0:
        return np.array([float(distortion), 0.0, 0.0, 0.0, 0.0])
    return np.asarray(distortion, dtype=float)


def ring_cameras(
    n: int = 8,
    radius: float = 4.0,
    height: float = 2.0,
    size: tuple[int, int] = (640, 480),
    focal: float | None = None,
    look_at: Sequence[float] = (0.0, 0.0, 0.9),
    distortion: float | Sequence[float] | None = None,
    phase: float = 90.0,
) -> list[Camera]:
    """Cameras evenly spaced on a horizontal ring, all looking at one point.

    Parameters
    ----------
    n : int
        Number of cameras, named ``"01"``, ``"02"``, ...
    radius : float
        Ring radius around ``look_at``, metres.
    height : float
        Camera height above the floor, metres.
    size : (width, height)
        Image size, pixels.
    focal : float or None
        Focal length, pixels. ``None`` picks the largest that keeps a 1 m radius, 2.1 m tall cylinder
        around ``look_at`` in every view (room for the built-in motions).
    look_at : (x, y, z)
        Point every camera looks at, metres.
    distortion : float, sequence or None
        ``k1`` of a radial distortion, or a full OpenCV distortion vector; ``None`` for none.
    phase : float
        Angle of camera ``"01"`` on the ring, degrees counter-clockwise from +x (90: in front of a person
        facing +y).

    Returns
    -------
    list of Camera
    """
    if n < 1:
        raise ValueError(f"need at least one camera, got n={n}")
    target = np.asarray(look_at, dtype=float)
    dist = _distortion_vector(distortion)
    w, h = int(size[0]), int(size[1])
    cams = []
    for i in range(n):
        a = math.radians(phase + 360.0 * i / n)
        eye = np.array([target[0] + radius * math.cos(a), target[1] + radius * math.sin(a), height])
        R, t = _look_at(eye, target)
        f = focal if focal is not None else _fit_focal(eye, R, t, (w, h), dist, target[:2], 0.02 * min(w, h))
        K = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
        cams.append(Camera(f"{i + 1:02d}", K, dist, R, t, (w, h)))
    return cams


# --- the inverse lens model -------------------------------------------------------------------------------------
@njit(cache=True)
def _distort1(x, y, d):
    r2 = x * x + y * y
    radial = (1 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))) / (1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7])))
    return (x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x),
            y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y)  # fmt: skip


@njit(cache=True)
def _undistort_kernel(xd, yd, d, out):
    """Newton's method per point on OpenCV's distortion model (as :func:`distort_normalized`); NaN if it fails."""
    h = 1e-7
    for i in range(xd.shape[0]):
        tx, ty = xd[i], yd[i]
        x, y = tx, ty
        ok = False
        for _ in range(30):
            fx, fy = _distort1(x, y, d)
            rx, ry = fx - tx, fy - ty
            if abs(rx) < 1e-14 and abs(ry) < 1e-14:
                ok = True
                break
            ax, ay = _distort1(x + h, y, d)
            bx, by = _distort1(x, y + h, d)
            j11, j21 = (ax - fx) / h, (ay - fy) / h
            j12, j22 = (bx - fx) / h, (by - fy) / h
            det = j11 * j22 - j12 * j21
            if det == 0.0 or not math.isfinite(det):
                break
            x -= (j22 * rx - j12 * ry) / det
            y -= (-j21 * rx + j11 * ry) / det
        if not ok:
            fx, fy = _distort1(x, y, d)
            ok = abs(fx - tx) < 1e-10 and abs(fy - ty) < 1e-10
        out[i, 0] = x if ok else np.nan
        out[i, 1] = y if ok else np.nan


def _undistort_normalized(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert :func:`hullpose.io.cameras.distort_normalized` on normalised coordinates.

    Exactly consistent with :meth:`Camera.project` (whatever the OpenCV version); where the distortion
    model folds over (no inverse found) the result is NaN.
    """
    shape = np.shape(xd)
    out = np.empty((np.size(xd), 2))
    d = np.zeros(8)
    d[: len(dist)] = dist
    _undistort_kernel(np.ravel(xd).astype(np.float64), np.ravel(yd).astype(np.float64), d, out)
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape)


def reprojection_rms(a: Camera, b: Camera, points: np.ndarray) -> float:
    """RMS distance (pixels) between the projections of world points (N, 3) through two cameras."""
    d = a.project(points) - b.project(points)
    return float(np.sqrt(np.nanmean(np.sum(d * d, axis=1))))


def perturb_cameras(
    cameras: list[Camera], points: np.ndarray, *, rms_px: float = 2.0, mm_per_mrad: float = 1.0, seed: int = 0, units_per_mm: float = 1e-3
) -> list[Camera]:
    """Copies of ``cameras`` with their extrinsics wrong by a random rotation (about a random axis) and a
    random translation, scaled per camera so that ``points`` (N, 3, e.g. the ground-truth keypoints)
    reproject ``rms_px`` pixels RMS from where the exact camera puts them: the calibration error of a real
    rig. ``mm_per_mrad``: the translation's size (mm) per mrad of rotation; ``units_per_mm``: world units
    per millimetre (1e-3 for metres). Seeded, so a benchmark row can be rerun.
    """
    rng = np.random.default_rng(seed)
    out = []
    for cam in cameras:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        shift = rng.normal(size=3)
        shift /= np.linalg.norm(shift)

        def moved(scale: float) -> Camera:
            R = cv2.Rodrigues(axis * 1e-3 * scale)[0] @ cam.R
            t = cam.t + shift * mm_per_mrad * units_per_mm * scale
            return Camera(cam.name, cam.K.copy(), cam.dist.copy(), R, t, cam.size)

        scale = 1.0
        for _ in range(3):  # the error is nearly linear in the scale: a few secant steps hit it
            err = reprojection_rms(cam, moved(scale), points)
            scale *= rms_px / max(err, 1e-12)
        out.append(moved(scale))
    return out
