"""An exact nearest-point index over integer voxel coordinates, for the distances the body model reads.

The hull's surface (30,000-60,000 voxels at grid height 256) and the cleaned skeleton (~600) are
queried thousands of times per frame: the distance from each skeleton voxel to the surface, the
surface voxels within a head's reach of an end point, which skeleton voxel is nearest to each hull
voxel of a hand. The points are bucketed in cubic cells and each query searches rings of cells around
its own until no nearer point can be left, which is exact, like a k-d tree, and faster here.
"""

from __future__ import annotations

import numba
import numpy as np

#: Edge of the cells the surface voxels are bucketed in (voxels): a skeleton voxel is 2-20 voxels from
#: the surface, so its nearest surface voxel is found within one to three rings of cells.
SURFACE_CELL = 6


class VoxelIndex:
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


    def nearest_kind(self, queries: np.ndarray, is_a: np.ndarray) -> np.ndarray:
        """For each integer query voxel (M, 3): 1 when its nearest points include one of kind ``is_a``
        (a boolean per point) and none of the other kind is nearer, 0 when one of the other kind is
        nearer, 2 when the nearest of both kinds are equally near (exact: integer coordinates)."""
        q = np.ascontiguousarray(queries, dtype=np.int64).reshape(-1, 3)
        chunks = 1 if len(q) < 2000 else 2 * numba.get_num_threads()
        return _ownership(q, self.points, self.by_cell, self.starts, self.lo, self.dims, self.cell, np.flatnonzero(is_a), is_a[self.order], chunks)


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
