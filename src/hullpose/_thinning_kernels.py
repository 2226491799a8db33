"""Numba kernels for 3D thinning (private; see :mod:`hullpose.thinning` for the public API).

Conventions
-----------
Volumes are C-contiguous ``uint8`` arrays indexed ``[x, y, z]`` (z up), 1 = foreground, 0 = background, and
the kernels that walk a volume require a one-voxel background border (the wrapper crops and pads), so that
every neighbour of a foreground voxel is a valid index. Kernels work on the flat view: voxel ``(x, y, z)`` is
at ``(x * ny + y) * nz + z``.

The 3x3x3 neighbourhood of a point is a 27-bit integer: offset ``(a, b, c)`` in ``{-1, 0, 1}^3`` along
``(x, y, z)`` is bit ``k = (a + 1) + 3 (b + 1) + 9 (c + 1)``; the centre is bit 13.

Simple-point test: design choice
--------------------------------
Deleting ``p`` preserves topology (26-connected foreground, 6-connected background) iff (Bertrand & Malandain
1994; Saha & Chaudhuri 1994)

* the foreground of N26*(p) has exactly one 26-connected component, and
* the background of N18*(p) (p excluded) has exactly one 6-connected component that contains a face
  (6-)neighbour of p.

:func:`is_simple_pattern` decides both by flood fill on the bit pattern itself: a 26-dilation of a 27-bit set
is six shifts and masks (separable along x, y, z) and a 6-dilation seven, so a fill is a few iterations of a
few integer operations. Thinning itself looks the answer up in a 2^26-bit table (8 MiB) built from that
function, because it measured faster. Measured on this machine (2-core AMD EPYC, 32 MiB L3, numba 0.68), on
capsule stick figures 256 voxels tall (~345k voxels, the benchmark's fallback volumes):

* one test on real surface patterns (shuffled): 17 ns by flood fill, 1.9 ns by table look-up;
* a whole 2-subiteration thinning: ~47 ms (flood fill) vs ~38 ms (table), median of 9 (the rest is reading
  the 26 neighbours, the candidate lists and the deletions);
* building the table: 0.75 s (plus ~1 s of numba compilation the first time), so it is built once and cached
  on disk (see :func:`hullpose.thinning.simple_table`); loading it takes ~20 ms, once per process.

An earlier version that read the neighbours with a branch per voxel spent most of its time in mispredicted
branches, and there the table gained nothing; the branch-free read in :func:`_pattern` halved the run time
and made the test itself the next cost worth removing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# --- bit masks over the 27-bit neighbourhood -------------------------------------------------------------

ALL27 = (1 << 27) - 1
CENTRE_BIT = 13
CENTRE = 1 << CENTRE_BIT


def _mask(pred) -> int:
    m = 0
    for k in range(27):
        a, b, c = k % 3 - 1, (k // 3) % 3 - 1, k // 9 - 1
        if pred(a, b, c):
            m |= 1 << k
    return m


N26_MASK = ALL27 & ~CENTRE
N18_MASK = _mask(lambda a, b, c: 1 <= abs(a) + abs(b) + abs(c) <= 2)
N6_MASK = _mask(lambda a, b, c: abs(a) + abs(b) + abs(c) == 1)
# Bits that must not receive a shifted bit (they would have wrapped around a row / a slab).
_NOT_X0 = ALL27 & ~_mask(lambda a, b, c: a == -1)
_NOT_X2 = ALL27 & ~_mask(lambda a, b, c: a == 1)
_NOT_Y0 = ALL27 & ~_mask(lambda a, b, c: b == -1)
_NOT_Y2 = ALL27 & ~_mask(lambda a, b, c: b == 1)

# Directions, in the order U, D, N, S, E, W: (dx, dy, dz).
DIRECTIONS = ("U", "D", "N", "S", "E", "W")
DIRECTION_VECTORS = np.array(
    [(0, 0, 1), (0, 0, -1), (0, 1, 0), (0, -1, 0), (1, 0, 0), (-1, 0, 0)], dtype=np.int64
)


@njit(cache=True, inline="always")
def _dilate26(s):
    s = s | ((s << 1) & _NOT_X0) | ((s >> 1) & _NOT_X2)
    s = s | ((s << 3) & _NOT_Y0) | ((s >> 3) & _NOT_Y2)
    s = s | (s << 9) | (s >> 9)
    return s & ALL27


@njit(cache=True, inline="always")
def _dilate6(s):
    return (
        s
        | ((s << 1) & _NOT_X0)
        | ((s >> 1) & _NOT_X2)
        | ((s << 3) & _NOT_Y0)
        | ((s >> 3) & _NOT_Y2)
        | (s << 9)
        | (s >> 9)
    ) & ALL27


@njit(cache=True)
def is_simple_pattern(m):
    """Whether the centre of the 27-bit neighbourhood ``m`` is a (26, 6) simple point (centre bit ignored)."""
    fg = m & N26_MASK
    if fg == 0:
        return False  # isolated point: deleting it removes a component
    bg = ~m & N18_MASK
    face_bg = bg & N6_MASK
    if face_bg == 0:
        return False  # interior point: deleting it creates a cavity
    # Background: the 6-component (within N18*) of one face neighbour must hold all background face neighbours.
    comp = face_bg & -face_bg
    while True:
        nxt = _dilate6(comp) & bg
        if nxt == comp:
            break
        comp = nxt
    if face_bg & ~comp:
        return False
    # Foreground: N26* must be one 26-connected component.
    comp = fg & -fg
    while True:
        nxt = _dilate26(comp) & fg
        if nxt == comp:
            break
        comp = nxt
    return comp == fg


@njit(cache=True, inline="always")
def _popcount(m):
    # SWAR popcount of a 32-bit value (numba exposes no popcnt intrinsic portably).
    m = m - ((m >> 1) & 0x55555555)
    m = (m & 0x33333333) + ((m >> 2) & 0x33333333)
    m = (m + (m >> 4)) & 0x0F0F0F0F
    return ((m * 0x01010101) & 0xFFFFFFFF) >> 24


@njit(cache=True)
def neighbour_offsets(ny, nz):
    """Flat-index offsets of the 27 neighbourhood positions, in bit order (centre offset is 0)."""
    off = np.empty(27, dtype=np.int64)
    for k in range(27):
        a = k % 3 - 1
        b = (k // 3) % 3 - 1
        c = k // 9 - 1
        off[k] = (a * ny + b) * nz + c
    return off


@njit(cache=True, inline="always")
def _pattern(img, i, off):
    # Branch-free: surface patterns are unpredictable, and mispredicted branches cost more than the reads.
    m = 0
    for k in range(27):
        m |= np.int64(img[i + off[k]]) << k
    return m & N26_MASK


@njit(cache=True)
def count_neighbours_flat(img, ny, nz):
    """Number of foreground 26-neighbours of every foreground voxel (0 on background); padded input."""
    off = neighbour_offsets(ny, nz)
    out = np.zeros(img.size, dtype=np.uint8)
    for i in range(img.size):
        if img[i]:
            c = 0
            for k in range(27):
                if k != CENTRE_BIT and img[i + off[k]]:
                    c += 1
            out[i] = c
    return out


@njit(cache=True)
def simple_points_flat(img, ny, nz):
    """1 where a foreground voxel is simple, else 0; padded input."""
    off = neighbour_offsets(ny, nz)
    out = np.zeros(img.size, dtype=np.uint8)
    for i in range(img.size):
        if img[i] and is_simple_pattern(_pattern(img, i, off)):
            out[i] = 1
    return out


# --- the 2^26-entry table of simple patterns -------------------------------------------------------------

TABLE_SIZE = 1 << 23  # bytes: one bit per pattern of the 26 neighbours
TABLE_SIMPLE_COUNT = 25_985_144  # number of simple patterns, an integrity check of a cached table


@njit(cache=True, inline="always")
def _table_index(m):
    return (m & ((1 << CENTRE_BIT) - 1)) | ((m >> (CENTRE_BIT + 1)) << CENTRE_BIT)


@njit(cache=True)
def build_simple_table():
    """The bit table of :func:`is_simple_pattern` over all 2^26 neighbour patterns (~0.75 s)."""
    table = np.zeros(TABLE_SIZE, dtype=np.uint8)
    for idx in range(1 << 26):
        m = (idx & ((1 << CENTRE_BIT) - 1)) | ((idx >> CENTRE_BIT) << (CENTRE_BIT + 1))
        if is_simple_pattern(m):
            table[idx >> 3] |= np.uint8(1 << (idx & 7))
    return table


@njit(cache=True)
def table_agrees(table, patterns):
    """Whether the table gives :func:`is_simple_pattern` on every 27-bit pattern given (a spot check)."""
    for m in patterns:
        idx = _table_index(m)
        if ((table[idx >> 3] >> (idx & 7)) & 1) != is_simple_pattern(m):
            return False
    return True


@njit(cache=True)
def table_count(table):
    """Number of set bits in the table."""
    c = 0
    for b in table:
        c += _popcount(np.int64(b))
    return c


@njit(cache=True, inline="always")
def _simple(table, m):
    if table.size == 0:
        return is_simple_pattern(m)
    idx = _table_index(m)
    return ((table[idx >> 3] >> (idx & 7)) & 1) != 0


@njit(cache=True)
def thin_flat(img, ny, nz, dir_sets, table, fixed, fewest_first=True):
    """Hybrid (mark in parallel, then delete sequentially) directional thinning, in place.

    Parameters
    ----------
    img : (V,) ndarray of uint8
        Flat padded volume, modified in place.
    ny, nz : int
        Sizes of the padded volume along y and z.
    dir_sets : (S,) ndarray of int64
        One bit set per subiteration over the six directions (bit d = ``DIRECTIONS[d]``); a point is a border
        point of a subiteration when its 6-neighbour in at least one of the set's directions is background.
    table : (2**23,) ndarray of uint8, or empty
        The bit table of simple patterns (:func:`build_simple_table`); if empty, simple points are tested
        directly with :func:`is_simple_pattern` (same results, slower).
    fixed : (V,) ndarray of uint8, or empty
        Nonzero where a voxel must never be deleted (anchor points: the skeleton keeps a branch to each).
    fewest_first : bool
        Visit the marked points of a subiteration in increasing order of their number of foreground
        26-neighbours (counted when marked; ties in list order) rather than in list order. See below.

    Returns
    -------
    int
        Number of deleted voxels.

    Notes
    -----
    The order in which the marked points are re-checked and deleted is free in the method, and it matters:
    a point whose neighbours are deleted before it may be left with a single neighbour, i.e. become an end
    point and seed a spurious branch. Visiting the most protruding points (fewest neighbours) first deletes
    such points while they are still deletable. Over 91 test volumes (capsules of radius 4-15 in 13
    axis directions and 24 slight tilts, three tori, twelve stick figures), the 2-subiteration scheme left
    208 spurious end points on 21 volumes in list order and 117 on 13 fewest-first (a dynamic order, updated
    as neighbours go, did no better); the 6-subiteration scheme left none either way. The counting sort
    costs a few per cent.
    """
    off = neighbour_offsets(ny, nz)
    off6 = np.empty(6, dtype=np.int64)
    off6[0] = 1  # U: +z
    off6[1] = -1  # D: -z
    off6[2] = nz  # N: +y
    off6[3] = -nz  # S: -y
    off6[4] = ny * nz  # E: +x
    off6[5] = -ny * nz  # W: -x

    n = img.size
    in_list = np.zeros(n, dtype=np.uint8)  # 1 while a voxel is in the candidate list

    # Candidates: foreground voxels with a background 6-neighbour (border points for some direction).
    cap = 1024
    cand = np.empty(cap, dtype=np.int64)
    ncand = 0
    for i in range(n):
        if img[i]:
            for d in range(6):
                if img[i + off6[d]] == 0:
                    if ncand == cap:
                        cap *= 2
                        tmp = np.empty(cap, dtype=np.int64)
                        tmp[:ncand] = cand[:ncand]
                        cand = tmp
                    cand[ncand] = i
                    ncand += 1
                    in_list[i] = 1
                    break

    marked = np.empty(cap, dtype=np.int64)
    nbcount = np.empty(cap, dtype=np.uint8)
    order = np.empty(cap, dtype=np.int64)
    hist = np.zeros(28, dtype=np.int64)
    deleted_total = 0
    while True:
        deleted_pass = 0
        for s in range(dir_sets.size):
            dirs = dir_sets[s]
            # Phase 1: mark, on the volume as it is at the start of the subiteration.
            if marked.size < ncand:
                marked = np.empty(cand.size, dtype=np.int64)
                nbcount = np.empty(cand.size, dtype=np.uint8)
                order = np.empty(cand.size, dtype=np.int64)
            nmarked = 0
            keep = 0
            for j in range(ncand):
                i = cand[j]
                if img[i] == 0:
                    in_list[i] = 0
                    continue  # deleted: drop from the list
                cand[keep] = i
                keep += 1
                border = False
                for d in range(6):
                    if (dirs >> d) & 1 and img[i + off6[d]] == 0:
                        border = True
                        break
                if not border:
                    continue
                if fixed.size and fixed[i]:
                    continue
                m = _pattern(img, i, off)
                c = _popcount(m)
                if c == 1 or not _simple(table, m):
                    continue
                marked[nmarked] = i
                nbcount[nmarked] = c
                nmarked += 1
            ncand = keep
            if nmarked == 0:
                continue
            visit = marked
            if fewest_first:  # stable counting sort by neighbour count
                hist[:] = 0
                for j in range(nmarked):
                    hist[nbcount[j] + 1] += 1
                for c in range(1, 28):
                    hist[c] += hist[c - 1]
                for j in range(nmarked):
                    c = nbcount[j]
                    order[hist[c]] = marked[j]
                    hist[c] += 1
                visit = order
            # Phase 2: re-check and delete, one point at a time.
            for j in range(nmarked):
                i = visit[j]
                m = _pattern(img, i, off)
                if _popcount(m) == 1 or not _simple(table, m):
                    continue
                img[i] = 0
                deleted_pass += 1
                for d in range(6):  # face neighbours become border points
                    q = i + off6[d]
                    if img[q] and not in_list[q]:
                        if ncand == cand.size:
                            tmp = np.empty(cand.size * 2, dtype=np.int64)
                            tmp[:ncand] = cand[:ncand]
                            cand = tmp
                        cand[ncand] = q
                        ncand += 1
                        in_list[q] = 1
        deleted_total += deleted_pass
        if deleted_pass == 0:
            break
    return deleted_total
