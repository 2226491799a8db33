"""What the body model reads from the hull: its surface, distances to it, and the voxels a body part owns.

All coordinates are voxel indices of the hull's grid (floats allowed); distances are in voxels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.spatial import cKDTree

from hullpose.body.voxel_index import VoxelIndex
from hullpose.skeleton.graph import SkeletonGraph


def surface_voxels(occ: np.ndarray) -> np.ndarray:
    """Indices (N, 3) of occupied voxels with a 6-neighbour outside (the grid's faces count as outside), in C order."""
    return surface_and_subsample(occ)[0]


def surface_and_subsample(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hull's surface voxels (see :func:`surface_voxels`) and its voxels at even indices along every
    axis (the grid subsampled by 2, in full-grid indices), both (N, 3) in C order.

    One numba pass over slabs of the grid on numba's threads, skipping the rows along z that one
    vectorised ``any`` found empty (60 % of a hull grid's rows); the slabs' voxels are then joined in
    order. Six shifted whole-grid ANDs and two flatnonzero calls took 13 ms on a 159x231x260 hull; one
    numba thread without the row skip 2.4 ms; this 3.6 ms against 4.3 ms in one thread with the skip
    on the squat's hulls inside the pipeline (where the grid is no longer in the cache).
    """
    o = np.ascontiguousarray(occ, dtype=bool)
    rows = o.any(axis=2)
    slabs = np.linspace(0, o.shape[0], min(o.shape[0], 2 * numba.get_num_threads()) + 1).astype(np.int64)
    # room for every voxel of a slab's non-empty rows, so that the slabs are filled side by side
    per_x = rows.sum(axis=1) * o.shape[2]
    room = np.concatenate([[0], np.cumsum([per_x[a:b].sum() for a, b in zip(slabs[:-1], slabs[1:])])]).astype(np.int64)
    surf, sub, n_surf, n_sub = _surface_kernel(o.view(np.uint8), rows, slabs, room)
    return _join_slabs(surf, room, n_surf), _join_slabs(sub, room, n_sub)


def _join_slabs(out: np.ndarray, room: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The first ``counts[c]`` rows from ``room[c]`` on, for every slab c, in order."""
    if len(counts) == 0:
        return np.zeros((0, 3), np.int64)
    return np.concatenate([out[room[c] : room[c] + counts[c]] for c in range(len(counts))])


@numba.njit(cache=True, boundscheck=False, nogil=True, parallel=True)
def _surface_kernel(o, rows, slabs, room):  # pragma: no cover - compiled
    """Per slab of x: its surface voxels and its even voxels, written from ``room[slab]`` on, and their counts."""
    X, Y, Z = o.shape
    surf = np.empty((room[-1], 3), np.int64)
    sub = np.empty((room[-1], 3), np.int64)
    n_surf = np.zeros(len(slabs) - 1, np.int64)
    n_sub = np.zeros(len(slabs) - 1, np.int64)
    for c in numba.prange(len(slabs) - 1):
        n, m = room[c], room[c]
        for x in range(slabs[c], slabs[c + 1]):
            for y in range(Y):
                if not rows[x, y]:
                    continue
                even_row = x % 2 == 0 and y % 2 == 0
                for z in range(Z):
                    if not o[x, y, z]:
                        continue
                    if even_row and z % 2 == 0:
                        sub[m, 0], sub[m, 1], sub[m, 2] = x, y, z
                        m += 1
                    if (
                        x == 0 or y == 0 or z == 0 or x == X - 1 or y == Y - 1 or z == Z - 1
                        or not o[x - 1, y, z] or not o[x + 1, y, z]
                        or not o[x, y - 1, z] or not o[x, y + 1, z]
                        or not o[x, y, z - 1] or not o[x, y, z + 1]
                    ):
                        surf[n, 0], surf[n, 1], surf[n, 2] = x, y, z
                        n += 1
        n_surf[c], n_sub[c] = n - room[c], m - room[c]
    return surf, sub, n_surf, n_sub


@dataclass(frozen=True)
class HullCues:
    """What every registration pass reads from the hull, computed once per frame."""

    surface: VoxelIndex  # the hull's surface voxels
    radius: np.ndarray  # per skeleton voxel, the distance to the hull's surface (voxels)
    sub: np.ndarray  # the hull's voxels, every second one along each axis, for centroids and sections
    centre: np.ndarray  # the centroid of ``sub``
    floor: float  # the height of the hull's lowest voxel along ``up`` (the floor, most of the time)
    #: sphere fits already made this frame, by (voxel, radius): a second registration pass asks again
    fits: dict = field(default_factory=dict, compare=False)

    @classmethod
    def of(cls, hull_occupancy: np.ndarray, skeleton_points: np.ndarray, up: np.ndarray, lists: tuple[np.ndarray, np.ndarray] | None = None) -> "HullCues":
        """``lists``: the hull's surface voxels and its even voxels, in C order, when known (the thinning
        lists them: :func:`hullpose.skeleton.thinning.thin_listed`); else they are found in the grid."""
        surface, sub = surface_and_subsample(hull_occupancy) if lists is None else lists
        index = VoxelIndex(surface)
        return cls(index, index.nearest_distance(skeleton_points), sub, sub.mean(axis=0), float((sub @ up).min()))


def points_in_box(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The rows of ``points`` (in their order) inside the axis-aligned box [lo, hi].

    A cheap first cut before the exact tests of a body part's region (a slab, a cylinder), which then
    run on a few thousand hull voxels instead of all of them (30,000-60,000 at grid height 256).
    """
    return _gather_in_box(points, np.asarray(lo, np.float64), np.asarray(hi, np.float64))


def box_around(centre: np.ndarray, axes: list[np.ndarray], half: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned box (lo, hi) around a box centred at ``centre`` with orthonormal ``axes`` and
    half-extents ``half`` along them, one voxel wider on every side (against rounding)."""
    reach = sum(h * np.abs(a) for a, h in zip(axes, half)) + 1.0
    return centre - reach, centre + reach


@numba.njit(cache=True)
def _in_box(points, lo, hi):  # pragma: no cover - compiled
    out = np.empty(points.shape[0], np.bool_)
    for i in range(points.shape[0]):
        out[i] = lo[0] <= points[i, 0] <= hi[0] and lo[1] <= points[i, 1] <= hi[1] and lo[2] <= points[i, 2] <= hi[2]
    return out


@numba.njit(cache=True)
def _gather_in_box(points, lo, hi):  # pragma: no cover - compiled
    """The rows of ``points`` inside the box, in order (a boolean mask and fancy indexing took 0.3 ms)."""
    keep = _in_box(points, lo, hi)
    out = np.empty((keep.sum(), 3), points.dtype)
    n = 0
    for i in range(points.shape[0]):
        if keep[i]:
            out[n, 0], out[n, 1], out[n, 2] = points[i, 0], points[i, 1], points[i, 2]
            n += 1
    return out


#: Cells of the skeleton voxels' index (voxels): a skeleton is a set of curves, sparse in its box.
OWNER_CELL = 10


class PartCentroids:
    """Centroids of the hull voxels that the end parts of the skeleton's branches own.

    Each (subsampled) hull voxel belongs to its nearest skeleton voxel of the cleaned tree; a hand's or a
    foot's centre is the centroid of the voxels owned by the last part of its branch. Where a hull voxel
    is equally near a voxel of the part and another skeleton voxel, a k-d tree over the skeleton's voxels
    decides, as it decided for every voxel before: the ownership test itself is a bucketed search that
    stops at the first nearer voxel outside the part (0.9 -> 0.2 ms a part on the squat).
    """

    def __init__(self, sg: SkeletonGraph, cues: HullCues, reach: float, stature: float):
        g = sg.graph
        self.sg, self.cues, self.reach, self.stature = sg, cues, reach, stature
        self.keep_vox = np.array(sorted({v for _, _, d in g.edges(data=True) for v in d["path"]}))
        self.index = VoxelIndex(sg.points[self.keep_vox], cell=OWNER_CELL)
        self._tie_tree: cKDTree | None = None

    def _owned(self, cand: np.ndarray, sel: np.ndarray) -> np.ndarray:
        """Whether each candidate hull voxel's nearest skeleton voxel is one of ``sel``."""
        is_sel = np.isin(self.keep_vox, sel)
        status = self.index.nearest_kind(cand, is_sel)
        ties = status == 2
        if ties.any():
            if self._tie_tree is None:
                self._tie_tree = cKDTree(self.index.points)
            status[ties] = is_sel[self._tie_tree.query(cand[ties], k=1)[1]]
        return status == 1

    def beyond(self, path_vox: list[int], arc: np.ndarray, s_from: float) -> np.ndarray | None:
        """Centroid of the hull voxels owned by the part of a (raw voxel) path beyond arc length ``s_from``.

        Only hull points near the part's bounding box are looked at: within twice the hull's largest
        radius around the part (plus 2 % of the stature), at most ``reach`` (a hand or a foot owns
        nothing farther away). An arm lying along the torso would otherwise bring in the whole torso
        to be assigned: 4-8 ms a limb on a squat, 1-2 ms this way. None when it owns fewer than 5 voxels.
        """
        sel = np.asarray(path_vox)[arc >= s_from]
        if sel.size == 0:
            return None
        p = self.sg.points[sel]
        sub = self.cues.sub
        margin = min(self.reach, 2.0 * float(self.cues.radius[sel].max()) + 0.02 * self.stature)
        cand = _gather_in_box(sub, p.min(axis=0) - margin, p.max(axis=0) + margin)
        m = self._owned(cand, sel) if len(cand) else np.zeros(0, bool)
        return cand[m].mean(axis=0) if m.sum() >= 5 else None
