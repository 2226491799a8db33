"""What the body model reads from the hull: its surface, distances to it, and the voxels a body part owns.

All coordinates are voxel indices of the hull's grid (floats allowed); distances are in voxels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.spatial import cKDTree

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


#: Edge of the cells the surface voxels are bucketed in (voxels): a skeleton voxel is 2-20 voxels from
#: the surface, so its nearest surface voxel is found within one to three rings of cells.
SURFACE_CELL = 6


class SurfaceIndex:
    """Nearest-distance and ball queries over a set of integer voxel coordinates (the hull's surface).

    The points are bucketed in cubic cells and a query looks through rings of cells around its own until
    no nearer point can be left: exact, like a k-d tree, and 5-10x faster here, where a k-d tree over the
    30,000-60,000 surface voxels of a hull took 3-4 ms to build and as long to query for a skeleton's
    1,000 voxels. Distances are computed as scipy's cKDTree computes them (the squared differences summed
    in axis order, then the square root), so they are the same numbers.
    """

    def __init__(self, points: np.ndarray, cell: int = SURFACE_CELL):
        self.points = np.ascontiguousarray(points, dtype=np.int64).reshape(-1, 3)
        self.cell = int(cell)
        self.order, self.starts, self.lo, self.dims = _bucket(self.points, self.cell)
        # the points in cell order too: a query then reads each cell's points one after another, not
        # scattered over the whole array (surface distances 10-20 % faster)
        self.by_cell = self.points[self.order]

    def nearest_distance(self, queries: np.ndarray) -> np.ndarray:
        """Distance from each query point (M, 3) to its nearest point (inf when there are none)."""
        q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        if len(q) < 256:
            return _nearest(q, self.by_cell, self.starts, self.lo, self.dims, self.cell)
        return _nearest_in_chunks(q, self.by_cell, self.starts, self.lo, self.dims, self.cell, 2 * numba.get_num_threads())

    def within(self, centre: np.ndarray, radius: float) -> np.ndarray:
        """The points (K, 3) within ``radius`` of ``centre`` (distance <= radius), in the order they were given."""
        c = np.asarray(centre, dtype=np.float64).reshape(3)
        idx = _within(c, float(radius), self.by_cell, self.order, self.starts, self.lo, self.dims, self.cell)
        return self.points[np.sort(idx)]


@numba.njit(cache=True, nogil=True)
def _bucket(points, cell):  # pragma: no cover - compiled
    """Point indices sorted (stably) by cell, where each cell's run starts (a counting sort), the cells'
    origin and their number along each axis."""
    n = points.shape[0]
    lo = np.zeros(3, np.int64)
    hi = np.zeros(3, np.int64)
    if n:
        for a in range(3):  # numpy's min(axis=0) over an (N, 3) array is strided: 1.5 ms for 50,000 points
            lo[a], hi[a] = points[0, a], points[0, a]
        for i in range(n):
            for a in range(3):
                lo[a] = min(lo[a], points[i, a])
                hi[a] = max(hi[a], points[i, a])
    dims = (hi - lo) // cell + 1
    ncell = dims[0] * dims[1] * dims[2]
    cell_of = np.empty(n, np.int64)
    starts = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        c = ((points[i, 0] - lo[0]) // cell * dims[1] + (points[i, 1] - lo[1]) // cell) * dims[2] + (points[i, 2] - lo[2]) // cell
        cell_of[i] = c
        starts[c + 1] += 1
    for c in range(ncell):
        starts[c + 1] += starts[c]
    fill = starts[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        order[fill[cell_of[i]]] = i
        fill[cell_of[i]] += 1
    return order, starts, lo, dims


@numba.njit(cache=True, inline="always")
def _cell_of(v, lo, dim, cell):  # pragma: no cover - compiled
    c = int(np.floor((v - lo) / cell))
    return min(max(c, 0), dim - 1)


@numba.njit(cache=True, inline="always")
def _d2(q, points, j):  # pragma: no cover - compiled
    d0 = q[0] - points[j, 0]
    d1 = q[1] - points[j, 1]
    d2 = q[2] - points[j, 2]
    return d0 * d0 + d1 * d1 + d2 * d2


@numba.njit(cache=True, inline="always")
def _axis_d2(v, lo, dim, cell, out):  # pragma: no cover - compiled
    """Squared distance from coordinate v to the voxels of each cell along one axis, into out[:dim]."""
    for c in range(dim):
        a = lo + c * cell
        d = max(a - v, v - (a + cell - 1), 0.0)
        out[c] = d * d


@numba.njit(cache=True, nogil=True)
def _nearest(queries, by_cell, starts, lo, dims, cell):  # pragma: no cover - compiled
    out = np.full(queries.shape[0], np.inf)
    if by_cell.shape[0] == 0:
        return out
    kmax = max(dims[0], max(dims[1], dims[2]))
    dx, dy, dz = np.empty(dims[0]), np.empty(dims[1]), np.empty(dims[2])
    for m in range(queries.shape[0]):
        q = queries[m]
        ci, cj, ck = _cell_of(q[0], lo[0], dims[0], cell), _cell_of(q[1], lo[1], dims[1], cell), _cell_of(q[2], lo[2], dims[2], cell)
        _axis_d2(q[0], lo[0], dims[0], cell, dx)
        _axis_d2(q[1], lo[1], dims[1], cell, dy)
        _axis_d2(q[2], lo[2], dims[2], cell, dz)
        best = np.inf
        # the previous query's answer bounds this one (triangle inequality; skeleton voxels come in runs
        # of neighbours), so cells farther than that are skipped from the start
        bound = np.inf
        if m > 0:
            step = np.sqrt(_d2(q, queries, m - 1))
            bound = (out[m - 1] + step) ** 2 * (1.0 + 1e-9) + 1e-9
        for k in range(kmax + 1):
            # every point of ring k is at least (k - 1) cells away along some axis (from q clamped into
            # the cells' box, which is no farther from them than q)
            if k >= 1 and ((k - 1) * cell) ** 2 > min(best, bound):
                break
            for i in range(max(ci - k, 0), min(ci + k, dims[0] - 1) + 1):
                for j in range(max(cj - k, 0), min(cj + k, dims[1] - 1) + 1):
                    dij = dx[i] + dy[j]
                    if dij > min(best, bound):
                        continue  # no cell of this column can hold a nearer point
                    edge = abs(i - ci) == k or abs(j - cj) == k
                    # the cells of ring k only: the whole column on the ring's sides, its two ends inside
                    l, last = max(ck - k, 0), min(ck + k, dims[2] - 1)
                    while l <= last:
                        if dij + dz[l] <= min(best, bound):
                            c = (i * dims[1] + j) * dims[2] + l
                            for s in range(starts[c], starts[c + 1]):
                                d = _d2(q, by_cell, s)
                                if d < best:
                                    best = d
                        l += 1 if edge or l != ck - k else 2 * k
        out[m] = np.sqrt(best)
    return out


# The queries in contiguous chunks on numba's threads (each chunk chains its own bounds): 1.9 -> 1.1 ms
# for a squat's 1,175 skeleton voxels on 2 cores. The distances do not depend on the chunking.
@numba.njit(cache=True, nogil=True, parallel=True)
def _nearest_in_chunks(queries, by_cell, starts, lo, dims, cell, chunks):  # pragma: no cover - compiled
    n = queries.shape[0]
    out = np.empty(n)
    for c in numba.prange(chunks):
        a, b = c * n // chunks, (c + 1) * n // chunks
        out[a:b] = _nearest(queries[a:b], by_cell, starts, lo, dims, cell)
    return out


@numba.njit(cache=True)
def _within(centre, radius, by_cell, order, starts, lo, dims, cell):  # pragma: no cover - compiled
    r2 = radius * radius
    i0, i1 = _cell_of(centre[0] - radius, lo[0], dims[0], cell), _cell_of(centre[0] + radius, lo[0], dims[0], cell)
    j0, j1 = _cell_of(centre[1] - radius, lo[1], dims[1], cell), _cell_of(centre[1] + radius, lo[1], dims[1], cell)
    k0, k1 = _cell_of(centre[2] - radius, lo[2], dims[2], cell), _cell_of(centre[2] + radius, lo[2], dims[2], cell)
    found = np.empty(by_cell.shape[0], np.int64)
    n = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            for k in range(k0, k1 + 1):
                c = (i * dims[1] + j) * dims[2] + k
                for s in range(starts[c], starts[c + 1]):
                    if _d2(centre, by_cell, s) <= r2:
                        found[n] = order[s]
                        n += 1
    return found[:n].copy()


@dataclass(frozen=True)
class HullSurface:
    """What the body model reads of the hull alone (no skeleton needed), computed once per frame."""

    index: SurfaceIndex  # the hull's surface voxels
    sub: np.ndarray  # the hull's voxels, every second one along each axis, for centroids and sections
    centre: np.ndarray  # the centroid of ``sub``
    floor: float  # the height of the hull's lowest voxel along ``up`` (the floor, most of the time)

    @classmethod
    def of(cls, hull_occupancy: np.ndarray, up: np.ndarray, lists: tuple[np.ndarray, np.ndarray] | None = None) -> "HullSurface":
        """``lists``: the hull's surface voxels and its even voxels, in C order, when known (the thinning
        lists them: :func:`hullpose.skeleton.thinning.thin_listed`)."""
        surface, sub = surface_and_subsample(hull_occupancy) if lists is None else lists
        return cls(SurfaceIndex(surface), sub, sub.mean(axis=0), float((sub @ up).min()))


@dataclass(frozen=True)
class HullCues:
    """What every registration pass reads from the hull, computed once per frame."""

    surface: SurfaceIndex  # the hull's surface voxels
    radius: np.ndarray  # per skeleton voxel, the distance to the hull's surface (voxels)
    sub: np.ndarray  # the hull's voxels, every second one along each axis, for centroids and sections
    centre: np.ndarray  # the centroid of ``sub``
    floor: float  # the height of the hull's lowest voxel along ``up`` (the floor, most of the time)
    #: sphere fits already made this frame, by (voxel, radius): a second registration pass asks again
    fits: dict = field(default_factory=dict, compare=False)

    @classmethod
    def of(cls, hull_occupancy: np.ndarray, skeleton_points: np.ndarray, up: np.ndarray, lists: tuple[np.ndarray, np.ndarray] | None = None) -> "HullCues":
        return cls.around(HullSurface.of(hull_occupancy, up, lists), skeleton_points)

    @classmethod
    def around(cls, hull: HullSurface, skeleton_points: np.ndarray) -> "HullCues":
        """The cues of a hull's surface for a skeleton's voxels (their distances to the surface)."""
        return cls(hull.index, hull.index.nearest_distance(skeleton_points), hull.sub, hull.centre, hull.floor)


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
        self.index = SurfaceIndex(sg.points[self.keep_vox], cell=OWNER_CELL)
        self._tie_tree: cKDTree | None = None

    def _owned(self, cand: np.ndarray, sel: np.ndarray) -> np.ndarray:
        """Whether each candidate hull voxel's nearest skeleton voxel is one of ``sel``."""
        ix = self.index
        is_sel = np.isin(self.keep_vox, sel)
        chunks = 1 if len(cand) < 2000 else 2 * numba.get_num_threads()
        status = _ownership(np.ascontiguousarray(cand, np.int64), ix.points, ix.by_cell, ix.starts, ix.lo, ix.dims, ix.cell, np.flatnonzero(is_sel), is_sel[ix.order], chunks)
        ties = status == 2
        if ties.any():
            if self._tie_tree is None:
                self._tie_tree = cKDTree(ix.points)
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


# The queries are independent: in chunks on numba's threads when there are many (a squat's hand resting
# on its knee has 17,000 of them).
@numba.njit(cache=True, nogil=True, parallel=True)
def _ownership(queries, points, by_cell, starts, lo, dims, cell, sel_idx, sel_by_cell, chunks):  # pragma: no cover - compiled
    n = queries.shape[0]
    out = np.empty(n, np.int8)
    for c in numba.prange(chunks):
        a, b = c * n // chunks, (c + 1) * n // chunks
        out[a:b] = _ownership_of(queries[a:b], points, by_cell, starts, lo, dims, cell, sel_idx, sel_by_cell)
    return out


@numba.njit(cache=True, nogil=True)
def _ownership_of(queries, points, by_cell, starts, lo, dims, cell, sel_idx, sel_by_cell):  # pragma: no cover - compiled
    """Per query voxel: 1 when its nearest point is one of ``sel_idx``, 0 when another point is nearer,
    2 when the nearest of both kinds are equally near (integer coordinates: exact distances)."""
    out = np.zeros(queries.shape[0], np.int8)
    kmax = max(dims[0], max(dims[1], dims[2]))
    dx, dy, dz = np.empty(dims[0]), np.empty(dims[1]), np.empty(dims[2])
    for m in range(queries.shape[0]):
        q = queries[m]
        best = np.int64(2**62)
        for s in sel_idx:
            d = (q[0] - points[s, 0]) ** 2 + (q[1] - points[s, 1]) ** 2 + (q[2] - points[s, 2]) ** 2
            best = min(best, d)
        ci, cj, ck = _cell_of(q[0], lo[0], dims[0], cell), _cell_of(q[1], lo[1], dims[1], cell), _cell_of(q[2], lo[2], dims[2], cell)
        _axis_d2(q[0], lo[0], dims[0], cell, dx)
        _axis_d2(q[1], lo[1], dims[1], cell, dy)
        _axis_d2(q[2], lo[2], dims[2], cell, dz)
        status = 1
        for k in range(kmax + 1):
            if status == 0 or (k >= 1 and ((k - 1) * cell) ** 2 > best):
                break
            for i in range(max(ci - k, 0), min(ci + k, dims[0] - 1) + 1):
                for j in range(max(cj - k, 0), min(cj + k, dims[1] - 1) + 1):
                    edge = abs(i - ci) == k or abs(j - cj) == k
                    for l in range(max(ck - k, 0), min(ck + k, dims[2] - 1) + 1):
                        if status == 0 or not (edge or abs(l - ck) == k) or dx[i] + dy[j] + dz[l] > best:
                            continue
                        c = (i * dims[1] + j) * dims[2] + l
                        for t in range(starts[c], starts[c + 1]):
                            if sel_by_cell[t]:
                                continue
                            d = (q[0] - by_cell[t, 0]) ** 2 + (q[1] - by_cell[t, 1]) ** 2 + (q[2] - by_cell[t, 2]) ** 2
                            if d < best:
                                status = 0
                                break
                            if d == best:
                                status = 2
        out[m] = status
    return out
