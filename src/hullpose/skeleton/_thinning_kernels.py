"""Numba kernels for 3D thinning (private; see :mod:`hullpose.skeleton.thinning` for the public API).

Conventions
-----------
Volumes are C-contiguous ``uint8`` arrays indexed ``[x, y, z]`` (z up), 1 = foreground, 0 = background. The
kernels that walk a flat volume require a one-voxel background border, so that every neighbour of a
foreground voxel is a valid index: voxel ``(x, y, z)`` is at ``(x * ny + y) * nz + z``. :func:`thin_volume`
crops to the foreground's bounding box and pads it itself.

The 3x3x3 neighbourhood of a point is a 27-bit integer: offset ``(a, b, c)`` in ``{-1, 0, 1}^3`` along
``(x, y, z)`` is bit ``k = (a + 1) + 3 (b + 1) + 9 (c + 1)``; the centre is bit 13. (The thinning loop packs
it z-fastest instead, which the same table answers: see "thinning" below.)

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
function, because it measured faster. Measured on this machine (2-core Intel Xeon VM, 2 MiB L2 per core,
numba 0.68) on the cached walk_0 hull (215k voxels):

* one test on the hull's real patterns (shuffled): 18.6 ns by flood fill, 1.1 ns by table look-up; the
  patterns met touch only ~4k of the table's 64-byte lines (~270 KB), so the table stays in cache and a
  smaller (symmetry-reduced) table would gain nothing;
* a whole 2-subiteration thinning: 18.6 ms (flood fill) vs 11.8 ms (table), median of 12;
* building the table: ~1 s (plus ~1 s of numba compilation the first time), so it is built once and cached
  on disk (see :func:`hullpose.skeleton.thinning.simple_table`); loading and checking it takes ~7 ms, once per process.

Speed of the thinning loop
--------------------------
The loop (:func:`thin_codes`) took 80 ms on walk_0 before the changes below, and takes ~9 ms (plus ~3 ms of
cropping, set-up and write-back in :func:`thin_volume`): by far the largest gain came from allocating the
lists once (see :func:`thin_codes`), then from the row-code volume and from branch-free marking. Tried and
dropped, each within 2-7 %: software prefetch of the next candidates, a hardware popcount intrinsic, face
tests read from the pattern instead of before it, a vectorised two-pass initial border scan (slower).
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


# --- thinning ---------------------------------------------------------------------------------------------
#
# The thinning loop works on a "row code" volume rather than on the 0/1 volume: byte i holds
#
#   bits 0-2  the foreground bits of voxels i-1, i, i+1, i.e. of the z-row of 3 centred on i (ROW_BITS; bit 1,
#             FG, is voxel i itself),
#   bit 3     whether voxel i is in the candidate list (IN_LIST),
#   bit 4     whether voxel i is fixed (FIXED).
#
# A neighbourhood is then 9 loads (one per (x, y) row) instead of 27, and the list membership and the anchors
# live in the voxels' own cache lines instead of two more volume-sized arrays. The 9 rows are packed z-fastest:
# offset (a, b, c) is bit (c+1) + 3 (b+1) + 9 (a+1), which is the documented x-fastest pattern of the
# neighbourhood transposed (x <-> z). The transposition is a symmetry of the cube, so a pattern is simple iff
# its transpose is, and the same table (and the same :func:`is_simple_pattern`) answers for either bit order;
# the neighbour count is the same too (tests/test_thinning.py checks the table's symmetry exhaustively).

ROW_BITS = 7
FG = 2
IN_LIST = 8
FIXED = 16


@njit(cache=True)
def bounding_box(vol):
    """Foreground bounding box of a 0/1 uint8 volume, and the foreground's z-extent on every (x, y) row.

    Returns ``(lo, hi, ext)``: int64 arrays of 3 (``hi`` exclusive; ``hi[0] == 0`` if there is no foreground)
    and an (X, Y, 2) int32 array of the first and one-past-the-last foreground z of each row (0, 0 if none),
    so that the later passes visit only the rows' foreground extents, not the whole box.
    """
    nx, ny, nz = vol.shape
    lo = np.array([nx, ny, nz], dtype=np.int64)
    hi = np.zeros(3, dtype=np.int64)
    ext = np.zeros((nx, ny, 2), dtype=np.int32)
    for x in range(nx):
        for y in range(ny):
            acc = 0
            for z in range(nz):  # branch-free: most rows are empty
                acc |= vol[x, y, z]
            if acc == 0:
                continue
            z0 = 0
            while vol[x, y, z0] == 0:
                z0 += 1
            z1 = nz
            while vol[x, y, z1 - 1] == 0:
                z1 -= 1
            ext[x, y, 0] = z0
            ext[x, y, 1] = z1
            lo[0] = min(lo[0], x)
            hi[0] = x + 1
            lo[1] = min(lo[1], y)
            hi[1] = max(hi[1], y + 1)
            lo[2] = min(lo[2], z0)
            hi[2] = max(hi[2], z1)
    return lo, hi, ext


@njit(cache=True)
def codes_from_volume(vol, fixed, lo, hi, ext):
    """The row-code volume (flat) of the box ``lo:hi`` of a 0/1 uint8 volume, padded with one voxel of
    background on every side (so that every neighbour of a foreground voxel is a valid index), and its
    foreground count. `ext` is from :func:`bounding_box`; `fixed` (nonzero = anchor, `vol`'s shape) may be
    empty.
    """
    by, bz = hi[1] - lo[1], hi[2] - lo[2]
    py, pz = by + 2, bz + 2
    code = np.zeros((hi[0] - lo[0] + 2) * py * pz, dtype=np.uint8)
    nfg = 0
    for x in range(lo[0], hi[0]):
        for y in range(lo[1], hi[1]):
            z0, z1 = ext[x, y, 0], ext[x, y, 1]
            if z0 == z1:
                continue
            d = ((x - lo[0] + 1) * py + (y - lo[1] + 1)) * pz + 1 - lo[2]  # code index of source voxel (x, y, 0)
            # One store per voxel from a running (previous, current, next) triple: 0.9 ms on kick_30, where
            # OR-ing every voxel into its three codes over whole rows took 5.3 ms (chained read-modify-writes).
            code[d + z0 - 1] = 4
            code[d + z1] = 1
            prev = 0
            cur = 1  # vol[x, y, z0] is foreground
            for z in range(z0, z1):
                nxt = np.uint8(vol[x, y, z + 1] != 0) if z + 1 < z1 else np.uint8(0)
                code[d + z] = prev | (cur << 1) | (nxt << 2)
                nfg += cur
                prev = cur
                cur = nxt
            if fixed.size:
                for z in range(z0, z1):
                    if fixed[x, y, z] and vol[x, y, z]:
                        code[d + z] |= FIXED
    return code, nfg


@njit(cache=True)
def initial_candidates(code, ny, nz, nfg, lo, hi, ext):
    """The border points (foreground voxels with a background 6-neighbour) of a row-code volume in
    flat-index order, flagged IN_LIST in `code`; returns ``(cand, ncand)``, ``cand`` sized ``nfg + 1`` for
    :func:`thin_codes`. Branch-free within the rows' foreground extents (`ext`, `lo`, `hi` as for
    :func:`codes_from_volume`; `ny`, `nz` are the padded sizes).
    """
    cand = np.empty(nfg + 1, dtype=np.int32)
    ncand = 0
    sx = ny * nz
    for x in range(lo[0], hi[0]):
        for y in range(lo[1], hi[1]):
            z0, z1 = ext[x, y, 0], ext[x, y, 1]
            d = ((x - lo[0] + 1) * ny + (y - lo[1] + 1)) * nz + 1 - lo[2]
            for i in range(d + z0, d + z1):
                c = code[i]
                inner = c & code[i + nz] & code[i - nz] & code[i + sx] & code[i - sx]
                flag = ((c >> 1) & 1) & (1 - (((c & 5) == 5) & ((inner >> 1) & 1)))
                cand[ncand] = i
                ncand += flag
                code[i] = c | (flag << 3)
    return cand, ncand


@njit(cache=True, inline="always")
def _pattern_zx(code, i, nz, sx):
    # The z-fastest 26-neighbourhood (centre bit cleared) from the 9 row codes around i; sx = ny * nz.
    m = (
        np.int64(code[i - sx - nz] & ROW_BITS)
        | np.int64(code[i - sx] & ROW_BITS) << 3
        | np.int64(code[i - sx + nz] & ROW_BITS) << 6
        | np.int64(code[i - nz] & ROW_BITS) << 9
        | np.int64(code[i] & ROW_BITS) << 12
        | np.int64(code[i + nz] & ROW_BITS) << 15
        | np.int64(code[i + sx - nz] & ROW_BITS) << 18
        | np.int64(code[i + sx] & ROW_BITS) << 21
        | np.int64(code[i + sx + nz] & ROW_BITS) << 24
    )
    return m & N26_MASK


@njit(cache=True)
def thin_codes(code, ny, nz, dir_sets, table, cand, ncand, fewest_first=True):
    """Hybrid (mark in parallel, then delete sequentially) directional thinning of a row-code volume, in place.

    Parameters
    ----------
    code : (V,) ndarray of uint8
        Flat padded row-code volume (see above), modified in place: FG bits are cleared as voxels go.
    ny, nz : int
        Sizes of the padded volume along y and z.
    dir_sets : (S,) ndarray of int64
        One bit set per subiteration over the six directions (bit d = ``DIRECTIONS[d]``); a point is a border
        point of a subiteration when its 6-neighbour in at least one of the set's directions is background.
    table : (2**23,) ndarray of uint8, or empty
        The bit table of simple patterns (:func:`build_simple_table`); if empty, simple points are tested
        directly with :func:`is_simple_pattern` (same results, slower).
    cand : (nfg + 1,) ndarray of int32
        The initial candidates (:func:`initial_candidates`) in ``cand[:ncand]``; used as the working list.
    ncand : int
    fewest_first : bool
        Visit the marked points of a subiteration in increasing order of their number of foreground
        26-neighbours (counted when marked; ties in list order) rather than in list order. See below.

    Returns
    -------
    int
        Number of deleted voxels.

    Notes
    -----
    Each subiteration scans the candidate list (initially the border points in flat-index order; the face
    neighbours of deleted points are appended as they go, and deleted points are dropped at the next scan),
    marks the border points for its directions that are simple and not end points, then visits the marked
    points and deletes each that is still simple and not an end point.

    The order in which the marked points are re-checked and deleted is free in the method, and it matters:
    a point whose neighbours are deleted before it may be left with a single neighbour, i.e. become an end
    point and seed a spurious branch. Visiting the most protruding points (fewest neighbours) first deletes
    such points while they are still deletable. Over 91 test volumes (capsules of radius 4-15 in 13
    axis directions and 24 slight tilts, three tori, twelve stick figures), the 2-subiteration scheme left
    208 spurious end points on 21 volumes in list order and 117 on 13 fewest-first (a dynamic order, updated
    as neighbours go, did no better); the 6-subiteration scheme left none either way. The counting sort
    costs a few per cent.

    Every voxel is in the list at most once and only foreground voxels join it, so no list outgrows the
    foreground count and all are allocated once. (An earlier version grew them by doubling inside the loops;
    re-binding an array variable there made numba pay reference counting on every iteration, which was 51
    of its 80 ms on the walk_0 hull.) Once a candidate is known to be a live border point, the rest of its
    test is branch-free, as is the appending of a deleted point's face neighbours: their outcomes are
    unpredictable, and a 0/1 flag that advances the output index is cheaper than a mispredicted branch.
    """
    sx = ny * nz
    off6 = np.empty(6, dtype=np.int64)
    off6[0] = 1  # U: +z
    off6[1] = -1  # D: -z
    off6[2] = nz  # N: +y
    off6[3] = -nz  # S: -y
    off6[4] = sx  # E: +x
    off6[5] = -sx  # W: -x
    # Per subiteration, the offsets of its directions' face neighbours.
    dir_off = np.zeros((dir_sets.size, 6), dtype=np.int64)
    dir_n = np.zeros(dir_sets.size, dtype=np.int64)
    for s in range(dir_sets.size):
        for d in range(6):
            if (dir_sets[s] >> d) & 1:
                dir_off[s, dir_n[s]] = off6[d]
                dir_n[s] += 1

    cap = cand.size  # nfg + 1: the unconditional writes may land one past the last entry
    marked = np.empty(cap, dtype=np.int32)
    nbcount = np.empty(cap, dtype=np.uint8)
    order = np.empty(cap, dtype=np.int32)
    hist = np.zeros(28, dtype=np.int64)

    deleted_total = 0
    while True:
        deleted_pass = 0
        for s in range(dir_sets.size):
            # Phase 1: mark, on the volume as it is at the start of the subiteration; drop deleted points.
            nmarked = 0
            keep = 0
            for j in range(ncand):
                i = np.int64(cand[j])
                ci = code[i]
                alive = (ci >> 1) & 1
                cand[keep] = i
                keep += alive
                code[i] = ci & ~(IN_LIST * (1 - alive))
                border = 0
                for t in range(dir_n[s]):
                    border |= 1 - ((code[i + dir_off[s, t]] >> 1) & 1)
                if not (alive & border):
                    continue
                m = _pattern_zx(code, i, nz, sx)
                c = _popcount(m)
                simple = 1 if _simple(table, m) else 0
                marked[nmarked] = i
                nbcount[nmarked] = c
                nmarked += (1 - ((ci >> 4) & 1)) & (1 if c != 1 else 0) & simple  # not fixed, not an end, simple
            ncand = keep
            if nmarked == 0:
                continue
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
            else:
                order[:nmarked] = marked[:nmarked]
            # Phase 2: re-check and delete, one point at a time.
            for j in range(nmarked):
                i = np.int64(order[j])
                m = _pattern_zx(code, i, nz, sx)
                if _popcount(m) == 1 or not _simple(table, m):
                    continue
                code[i] &= ~FG
                code[i - 1] &= ~4
                code[i + 1] &= ~1
                deleted_pass += 1
                for d in range(6):  # face neighbours become border points
                    q = i + off6[d]
                    cq = code[q]
                    add = ((cq >> 1) & 1) & (1 - ((cq >> 3) & 1))  # foreground, not yet listed
                    cand[ncand] = q
                    ncand += add
                    code[q] = cq | (IN_LIST * add)
        deleted_total += deleted_pass
        if deleted_pass == 0:
            break
    return deleted_total


@njit(cache=True)
def skeleton_into(code, out, lo, hi, ext):
    """Write the foreground of a row-code volume (as from :func:`codes_from_volume`) into `out`, on the rows'
    original foreground extents (`ext`); `out` must be background elsewhere."""
    py, pz = hi[1] - lo[1] + 2, hi[2] - lo[2] + 2
    for x in range(lo[0], hi[0]):
        for y in range(lo[1], hi[1]):
            d = ((x - lo[0] + 1) * py + (y - lo[1] + 1)) * pz + 1 - lo[2]
            for z in range(ext[x, y, 0], ext[x, y, 1]):
                out[x, y, z] = (code[d + z] >> 1) & 1


@njit(cache=True)
def _prepare(vol, fixed):
    """The foreground's box and rows' extents, its padded row-code volume and its border points (the
    initial candidates): ``(lo, hi, ext, code, ny, nz, cand, ncand)``; ``hi[0] == 0`` when it is empty."""
    lo, hi, ext = bounding_box(vol)
    ny, nz = hi[1] - lo[1] + 2, hi[2] - lo[2] + 2
    if hi[0] == 0:
        return lo, hi, ext, np.zeros(0, np.uint8), ny, nz, np.zeros(0, np.int32), 0
    code, nfg = codes_from_volume(vol, fixed, lo, hi, ext)
    cand, ncand = initial_candidates(code, ny, nz, nfg, lo, hi, ext)
    return lo, hi, ext, code, ny, nz, cand, ncand


@njit(cache=True)
def thin_volume(vol, fixed, dir_sets, table, out, fewest_first=True):
    """Thin a 0/1 uint8 volume into `out` (uint8 or a bool array's uint8 view, background on entry; may be
    `vol` itself); `fixed` (nonzero = never deleted, `vol`'s shape) may be empty. Voxels outside the
    volume are background. Returns the number of deleted voxels.

    Crops to the foreground's bounding box, builds its padded row-code volume and initial candidates,
    runs :func:`thin_codes` and writes the skeleton back.
    """
    lo, hi, ext, code, ny, nz, cand, ncand = _prepare(vol, fixed)
    if hi[0] == 0:
        return 0
    deleted = thin_codes(code, ny, nz, dir_sets, table, cand, ncand, fewest_first)
    skeleton_into(code, out, lo, hi, ext)
    return deleted


@njit(cache=True)
def thin_volume_listed(vol, fixed, dir_sets, table, out, fewest_first=True):
    """:func:`thin_volume`, also returning three voxel lists it makes on the way, (N, 3) int64 in C order:
    the volume's border points before thinning (foreground with a background 6-neighbour, outside the
    volume counting as background: its surface), the skeleton's voxels, and the volume's voxels whose
    indices are all even (the volume subsampled by 2), read while the volume is in the cache.
    """
    lo, hi, ext, code, ny, nz, cand, ncand = _prepare(vol, fixed)
    if hi[0] == 0:
        return 0, np.zeros((0, 3), np.int64), np.zeros((0, 3), np.int64), np.zeros((0, 3), np.int64)
    border = _voxels_of_codes(cand[:ncand], lo, ny, nz)  # before thin_codes reuses the list
    even = _even_voxels(vol, lo, hi, ext)  # while the volume is in the cache
    deleted = thin_codes(code, ny, nz, dir_sets, table, cand, ncand, fewest_first)
    skeleton_into(code, out, lo, hi, ext)
    return deleted, border, _foreground_voxels(code, lo, hi, ext), even


@njit(cache=True)
def _even_voxels(vol, lo, hi, ext):
    """Coordinates (N, 3), in C order, of the foreground voxels whose three indices are even."""
    n = 0
    for x in range(lo[0] + lo[0] % 2, hi[0], 2):
        for y in range(lo[1] + lo[1] % 2, hi[1], 2):
            for z in range(ext[x, y, 0] + ext[x, y, 0] % 2, ext[x, y, 1], 2):
                n += vol[x, y, z] != 0
    out = np.empty((n, 3), np.int64)
    n = 0
    for x in range(lo[0] + lo[0] % 2, hi[0], 2):
        for y in range(lo[1] + lo[1] % 2, hi[1], 2):
            for z in range(ext[x, y, 0] + ext[x, y, 0] % 2, ext[x, y, 1], 2):
                if vol[x, y, z]:
                    out[n, 0], out[n, 1], out[n, 2] = x, y, z
                    n += 1
    return out


@njit(cache=True)
def _voxels_of_codes(idx, lo, ny, nz):
    """Volume coordinates (N, 3) of flat indices into the padded row-code volume of the box at `lo`."""
    out = np.empty((idx.size, 3), np.int64)
    for k in range(idx.size):
        i = np.int64(idx[k])
        out[k, 0] = i // (ny * nz) - 1 + lo[0]
        out[k, 1] = (i // nz) % ny - 1 + lo[1]
        out[k, 2] = i % nz - 1 + lo[2]
    return out


@njit(cache=True)
def _foreground_voxels(code, lo, hi, ext):
    """Coordinates (N, 3), in C order, of a row-code volume's foreground on the rows' extents `ext`."""
    py, pz = hi[1] - lo[1] + 2, hi[2] - lo[2] + 2
    n = 0
    for x in range(lo[0], hi[0]):
        for y in range(lo[1], hi[1]):
            d = ((x - lo[0] + 1) * py + (y - lo[1] + 1)) * pz + 1 - lo[2]
            for z in range(ext[x, y, 0], ext[x, y, 1]):
                n += (code[d + z] >> 1) & 1
    out = np.empty((n, 3), np.int64)
    n = 0
    for x in range(lo[0], hi[0]):
        for y in range(lo[1], hi[1]):
            d = ((x - lo[0] + 1) * py + (y - lo[1] + 1)) * pz + 1 - lo[2]
            for z in range(ext[x, y, 0], ext[x, y, 1]):
                if (code[d + z] >> 1) & 1:
                    out[n, 0], out[n, 1], out[n, 2] = x, y, z
                    n += 1
    return out


@njit(cache=True)
def thin_flat(img, ny, nz, dir_sets, table, fixed, fewest_first=True):
    """:func:`thin_volume` on a flat padded 0/1 volume `img` (uint8, modified in place; sizes ``ny``, ``nz``
    along y and z); `fixed` (nonzero = anchor, `img`'s size) may be empty. Returns the number of deleted
    voxels. For tests and callers that hold a padded flat volume.
    """
    nx = img.size // (ny * nz)
    vol = img.reshape((nx, ny, nz))[1:-1, 1:-1, 1:-1]
    if fixed.size:
        pin = fixed.reshape((nx, ny, nz))[1:-1, 1:-1, 1:-1]
    else:
        pin = vol[:0]
    return thin_volume(vol, pin, dir_sets, table, vol, fewest_first)
