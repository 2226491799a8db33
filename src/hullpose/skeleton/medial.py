"""A frame's medial points: a compact trace of where its body is, kept for tracking.

The thinned skeleton runs along the hull's medial axis, and a limb's bones lie along it. Tracking works on
the gathered frames, long after their hulls are gone, so each frame keeps its skeleton's voxels thinned
out to one per cube of :data:`MEDIAL_CELL` voxels: a few hundred points (about 3 KB), in world
coordinates, float32.
"""

from __future__ import annotations

import numpy as np

from hullpose.hull.volume import Volume

#: Side of the cubes (voxels) the skeleton's voxels are thinned out to, one voxel each: 3 voxels is
#: about 2 cm at the default grid, finer than a limb's width.
MEDIAL_CELL = 3


def medial_points(voxels: np.ndarray, volume: Volume, cell: int = MEDIAL_CELL) -> np.ndarray:
    """(M, 3) float32 world positions of ``voxels`` (N, 3 voxel indices of a skeleton in ``volume``), one per
    ``cell``-sided cube (the first in C order: deterministic)."""
    vox = np.asarray(voxels, dtype=np.int64).reshape(-1, 3)
    if len(vox) == 0:
        return np.zeros((0, 3), np.float32)
    _, first = np.unique(vox // cell, axis=0, return_index=True)
    return volume.to_world(vox[np.sort(first)]).astype(np.float32)
