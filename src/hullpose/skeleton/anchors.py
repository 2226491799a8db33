"""Anchor voxels for the thinning: the tops of the hull's upward protrusions.

Curve thinning keeps a branch only where a tip forms while the volume is peeled; a round head on a
neck of similar width can shrink into the neck and leave no end point at all, and then no rule can find
the head. Pinning the top voxel of each upward peak of the hull (the head, and raised hands) makes the
thinning keep a branch out to it.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def top_peaks(occupancy: np.ndarray, up: np.ndarray, *, window: float = 0.15, upper: float = 0.5) -> np.ndarray:
    """Top voxels of the local maxima of the hull's height map.

    Parameters
    ----------
    occupancy : (X, Y, Z) ndarray of bool
        The hull; grid axes are the world axes.
    up : (3,) ndarray
        The world's up axis (one of +-x, +-y, +-z).
    window : float
        A peak is the highest column within a square of this share of the hull's height (0.15: the head
        top is higher than everything within ~25 cm of it, the shoulders are not).
    upper : float
        Only peaks in the upper part of the hull (above this share of its height) count.

    Returns
    -------
    (X, Y, Z) ndarray of bool
        One voxel per peak (the middle of a flat top).
    """
    occ = np.asarray(occupancy, bool)
    up = np.asarray(up, float)
    axis = int(np.argmax(np.abs(up)))
    vol = np.moveaxis(occ, axis, -1)
    if up[axis] < 0:
        vol = vol[..., ::-1]
    n = vol.shape[-1]
    filled = vol.any(axis=-1)
    if not filled.any():
        return np.zeros_like(occ)
    top = np.where(filled, n - 1 - np.argmax(vol[..., ::-1], axis=-1), -1)
    lo = int(np.flatnonzero(vol.any(axis=(0, 1)))[0])
    hi = int(top.max())
    extent = hi - lo + 1
    size = max(3, int(round(window * extent)) | 1)
    peaks = filled & (top == ndimage.maximum_filter(top, size=size, mode="constant", cval=-1))
    peaks &= top >= lo + upper * extent
    labels, count = ndimage.label(peaks, structure=np.ones((3, 3)))
    out = np.zeros(vol.shape, bool)
    for idx in ndimage.find_objects(labels):
        if idx is None:
            continue
        cells = np.argwhere(labels[idx] > 0) + [s.start for s in idx]
        i, j = cells[np.argmin(np.linalg.norm(cells - cells.mean(axis=0), axis=1))]
        out[i, j, top[i, j]] = True
    if up[axis] < 0:
        out = out[..., ::-1]
    return np.moveaxis(out, -1, axis)
