"""Polylines and point sets: resampling, points at an arc length, the sharpest bend, axes, sphere fits;
and the cross product the body model and the tracking use.

Coordinates are voxel indices (floats); arc lengths are in voxels along the polyline.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d


# np.cross spends most of its time moving axes about: on the one-frame poses the online tracker turns
# into joint rotations, every frame, inverse kinematics took 4.6 ms with it and takes 2.0 without (online
# tracking of walk 12.0 -> 11.1 ms a frame, medians of 5 interleaved runs), and the medial-axis search
# builds its middle joints' circles with it. The components below are the same products and
# differences, so the results are the same to the bit.
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The cross product of 3-vectors along the last axis, broadcast like ``np.cross``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2], a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length (M,) along a polyline (M, 3), starting at 0."""
    return np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def resample(points: np.ndarray, step: float = 1.0, smooth: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A polyline resampled every ``step`` (voxels) and optionally Gaussian-smoothed; returns points and arc length."""
    if len(points) < 2:
        return points.astype(float), np.zeros(len(points))
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0], np.cumsum(seg)])
    n = max(int(np.ceil(arc[-1] / step)) + 1, 2)
    s = np.linspace(0, arc[-1], n)
    res = np.stack([np.interp(s, arc, points[:, i]) for i in range(3)], axis=1)
    if smooth > 0 and n > 3:
        res = gaussian_filter1d(res, smooth / step, axis=0, mode="nearest")
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(res, axis=0), axis=1))])
    return res, s


def point_at(pts: np.ndarray, arc: np.ndarray, s: float) -> np.ndarray:
    """The polyline's point at arc length ``s`` (clipped to its ends)."""
    s = float(np.clip(s, arc[0], arc[-1]))
    return np.array([np.interp(s, arc, pts[:, i]) for i in range(3)])


def sharpest_bend(pts: np.ndarray, arc: np.ndarray, lo: float, hi: float, chord: float) -> tuple[float, float]:
    """Arc length in [lo, hi] where the polyline turns most over ``chord`` on each side, and that angle (deg)."""
    s = arc[(arc >= lo) & (arc <= hi)]
    if s.size == 0:
        return 0.5 * (lo + hi), 0.0

    def at(q):
        q = np.clip(q, arc[0], arc[-1])
        return np.stack([np.interp(q, arc, pts[:, i]) for i in range(3)], axis=1)

    p0, p1, p2 = at(s - chord), at(s), at(s + chord)
    d1, d2 = p1 - p0, p2 - p1
    n = np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    cos = np.where(n > 1e-12, (d1 * d2).sum(axis=1) / np.maximum(n, 1e-12), 1.0)
    ang = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    i = int(np.argmax(ang))
    return float(s[i]), float(ang[i])


def principal_axis(points: np.ndarray) -> np.ndarray:
    """Unit principal direction of a point set, pointing from its first point towards its last."""
    c = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    d = vt[0]
    if d @ (points[-1] - points[0]) < 0:
        d = -d
    return d / np.linalg.norm(d)


def sphere_fit(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares sphere through points (algebraic fit): centre, radius, RMS residual."""
    A = np.hstack([2 * points, np.ones((len(points), 1))])
    b = (points**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:3]
    r = float(np.sqrt(max(sol[3] + c @ c, 1e-12)))
    res = float(np.sqrt(np.mean((np.linalg.norm(points - c, axis=1) - r) ** 2)))
    return c, r, res


def unit(v: np.ndarray) -> np.ndarray | None:
    """``v`` scaled to length 1, or None when it is (nearly) zero."""
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else None
