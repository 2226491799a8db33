"""Topology-preserving 3D thinning of a voxel volume to a curve skeleton.

Axis convention
---------------
Volumes are indexed ``[x, y, z]`` with z up. The six directions of the directional (subiteration) thinning are

=====  ======  =====
name   offset  axis
=====  ======  =====
U      +z      up
D      -z      down
N      +y      north
S      -y      south
E      +x      east
W      -x      west
=====  ======  =====

Foreground is 26-connected, background 6-connected. Voxels outside the array are background.

Algorithms
----------
Both methods are *hybrid* directional thinning schemes (Palágyi et al. 2001): a subiteration first marks, in
parallel, every border point (for the subiteration's directions) that is simple and not an end point, then
visits the marked points one by one and deletes each that is *still* simple and not an end point. The
sequential re-check makes every deletion topology-preserving on its own, so the result has the topology of the
input, and passes repeat until one deletes nothing, so the result contains no deletable point. The marked points
are visited in increasing order of their number of foreground neighbours, which leaves fewer spurious branches
than scan order (measurements in :func:`hullpose.skeleton._thinning_kernels.thin_codes`).

``"2-subiteration"``
    Passes of two subiterations, over the direction sets {U, N, E} and {D, S, W}: the refinement used by the
    reference method, which halves the number of sweeps over the border.
``"6-subiteration"``
    Passes of six subiterations U, D, N, S, E, W, after Palágyi & Kuba (1998), with the same
    mark-then-recheck scheme; kept as a baseline.

References
----------
.. [1] K. Palágyi and A. Kuba, "A 3D 6-subiteration thinning algorithm for extracting medial lines",
       Pattern Recognition Letters 19(7):613-627, 1998.
.. [2] K. Palágyi and A. Kuba, "A parallel 3D 12-subiteration thinning algorithm", Graphical Models and
       Image Processing 61(4):199-221, 1999.
.. [3] K. Palágyi, E. Sorantin, E. Balogh, A. Kuba, Cs. Halmai, B. Erdőhelyi and K. Hausegger, "A sequential
       3D thinning algorithm and its medical applications", IPMI 2001, LNCS 2082:409-415.
.. [4] G. Bertrand and G. Malandain, "A new characterization of three-dimensional simple points",
       Pattern Recognition Letters 15(2):169-175, 1994.
.. [5] P. K. Saha and B. B. Chaudhuri, "Detection of 3-D simple points for topology preserving
       transformations with application to thinning", IEEE TPAMI 16(10):1028-1032, 1994.
"""

from __future__ import annotations

import functools
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullpose.skeleton import _thinning_kernels as _k

__all__ = ["METHODS", "Thinned", "thin", "thin_listed", "is_simple", "count_neighbours", "simple_points", "simple_table", "cache_dir"]

#: Direction sets of one pass of each method (subiterations in order).
METHODS: dict[str, tuple[tuple[str, ...], ...]] = {
    "2-subiteration": (("U", "N", "E"), ("D", "S", "W")),
    "6-subiteration": (("U",), ("D",), ("N",), ("S",), ("E",), ("W",)),
}


def cache_dir() -> Path:
    """Where hullpose caches computed data: ``$HULLPOSE_CACHE_DIR``, else ``$XDG_CACHE_HOME/hullpose``,
    else ``~/.cache/hullpose``."""
    if os.environ.get("HULLPOSE_CACHE_DIR"):
        return Path(os.environ["HULLPOSE_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hullpose"


_TABLE_FILE = "simple26-v1.npy"


def _table_ok(table) -> bool:
    if not isinstance(table, np.ndarray) or table.dtype != np.uint8 or table.shape != (_k.TABLE_SIZE,):
        return False
    if _k.table_count(table) != _k.TABLE_SIMPLE_COUNT:
        return False
    probe = np.random.default_rng().integers(0, 1 << 27, 4096) & _k.N26_MASK
    return bool(_k.table_agrees(table, probe))


@functools.lru_cache(maxsize=1)
def simple_table() -> np.ndarray:
    """The bit table of simple points over all 2^26 patterns of the 26 neighbours (8 MiB), used by :func:`thin`.

    Loaded from ``cache_dir() / "simple26-v1.npy"`` when that file is present and passes a check (size, number
    of simple patterns, 4096 random patterns against :func:`is_simple`); otherwise built (~1 s) and saved
    there atomically, if the directory is writable. Memoised per process.

    Returns
    -------
    table : (2**23,) ndarray of uint8
        Bit ``i & 7`` of byte ``i >> 3`` says whether pattern ``i`` is simple, where ``i`` lists the
        neighbours' bits ``k = x + 3 y + 9 z`` (offsets + 1) with the centre bit 13 squeezed out.
    """
    path = cache_dir() / _TABLE_FILE
    try:
        table = np.load(path, allow_pickle=False)
        if _table_ok(table):
            table.setflags(write=False)
            return table
    except (OSError, ValueError):
        pass
    table = _k.build_simple_table()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=_TABLE_FILE, suffix=".tmp", delete=False) as f:
            np.save(f, table)
        os.replace(f.name, path)  # atomic: concurrent processes never see half a file
    except OSError:
        pass  # read-only or full cache dir: keep the table in memory only
    table.setflags(write=False)
    return table


def _as_volume(volume, name: str = "thin") -> np.ndarray:
    arr = np.asarray(volume)
    if arr.ndim != 3:
        raise ValueError(f"{name} requires a 3D volume, got a {arr.ndim}D array of shape {arr.shape}")
    return arr


def thin(volume, *, method: str = "2-subiteration", fixed=None) -> np.ndarray:
    """Thin a 3D binary volume to a topology-preserving curve skeleton.

    Parameters
    ----------
    volume : (X, Y, Z) array_like of bool
        Occupancy indexed ``[x, y, z]`` (z up); any nonzero value is foreground. Not modified.
    method : {"2-subiteration", "6-subiteration"}, optional
        The directional scheme (see the module docstring): two subiterations per pass over {U, N, E} and
        {D, S, W} (default), or six, one per direction U, D, N, S, E, W (Palágyi & Kuba 1998 baseline).
    fixed : (X, Y, Z) array_like of bool, optional
        Anchor voxels that are never deleted, so the skeleton keeps a branch out to each (e.g. the top of
        the head, which otherwise can shrink into the neck). Topology is still preserved.

    Returns
    -------
    skeleton : (X, Y, Z) ndarray of bool
        The skeleton, a subset of the foreground with the same 26-connected components, 6-connected
        background components and Euler characteristic. No skeleton voxel is both simple and not an end point
        (a voxel with exactly one foreground 26-neighbour), so thinning it again changes nothing.

    Raises
    ------
    ValueError
        If `volume` is not 3D or `method` is unknown.

    Notes
    -----
    The work is done on the foreground's bounding box plus one voxel of background, with a list of border
    points as candidates instead of rescans of the grid, and simple points looked up in a table
    (:func:`simple_table`; the first call in a process loads it from disk, or builds it in ~1 s). On one
    core of a 2-core Xeon VM, hulls carved from the shared captures at grid height 256 (210k-265k voxels)
    thin in 12-16 ms and capsule figures 256 voxels tall (~345k voxels) in 16-19 ms, 11-14x faster than
    ``skimage.morphology.skeletonize`` (see ``benchmarks/bench_thinning.py``); the pipeline's cached hulls
    (190k-450k voxels) take 10-35 ms, the largest (squat frame 15, 712k voxels) ~48 ms. Both methods cost
    about the same, and give the same result, bit for bit, as the first version of the kernel, which was
    5-8x slower (the 51 ms it lost to reference counting is explained in
    :func:`hullpose.skeleton._thinning_kernels.thin_codes`).

    The 2-subiteration scheme peels the diagonal directions unevenly: on thick, slightly tilted tubes it can
    leave short spurious branches (extra end points) that the 6-subiteration scheme does not; prune short
    branches downstream, or use ``method="6-subiteration"``, which costs about the same here.

    References
    ----------
    K. Palágyi and A. Kuba, "A 3D 6-subiteration thinning algorithm for extracting medial lines",
    Pattern Recognition Letters 19(7):613-627, 1998; K. Palágyi et al., "A sequential 3D thinning algorithm
    and its medical applications", IPMI 2001. See the module docstring for the full list.

    Examples
    --------
    >>> import numpy as np
    >>> bar = np.zeros((7, 7, 20), dtype=bool)
    >>> bar[2:5, 2:5, 2:18] = True
    >>> skel = thin(bar)
    >>> int(skel.sum()) < int(bar.sum()), bool(skel[3, 3, 10])
    (True, True)
    """
    vol, pinned, dir_sets, out = _kernel_inputs(volume, method, fixed)
    _k.thin_volume(vol, pinned, dir_sets, simple_table(), out.view(np.uint8))
    return out


@dataclass(frozen=True)
class Thinned:
    """A thinning's result with the voxel lists found on the way, (N, 3) int64 voxel indices in C order."""

    skeleton: np.ndarray  # as :func:`thin` returns it
    surface: np.ndarray  # the volume's voxels with a background 6-neighbour (outside the grid counts as background)
    voxels: np.ndarray  # the skeleton's voxels
    even: np.ndarray  # the volume's voxels whose three indices are even (the volume subsampled by 2)


def thin_listed(volume, *, method: str = "2-subiteration", fixed=None) -> Thinned:
    """:func:`thin`, also listing the volume's surface voxels, the skeleton's voxels and the volume
    subsampled by 2.

    The thinning starts from the surface (its first candidates), crops the volume to its rows' extents
    and ends on the skeleton's rows, so it lists all three without another scan of the grid; the body
    model needs them, and scanning a 4 MB grid for each took 1-4 ms a frame once the grid had left the
    cache. Same parameters and errors as :func:`thin`.
    """
    vol, pinned, dir_sets, out = _kernel_inputs(volume, method, fixed)
    _, surface, voxels, even = _k.thin_volume_listed(vol, pinned, dir_sets, simple_table(), out.view(np.uint8))
    return Thinned(out, surface, voxels, even)


def _kernel_inputs(volume, method: str, fixed) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The thinning kernels' arguments: the volume and anchors as uint8, the direction sets, the output."""
    arr = _as_volume(volume)
    if method not in METHODS:
        raise ValueError(f"unknown thinning method {method!r}; expected one of {sorted(METHODS)}")
    vol = np.ascontiguousarray(arr).view(np.uint8) if arr.dtype == np.bool_ else (arr != 0).view(np.uint8)
    if fixed is not None:
        fixed = np.asarray(fixed, dtype=bool)
        if fixed.shape != arr.shape:
            raise ValueError(f"fixed must have the volume's shape {arr.shape}, got {fixed.shape}")
        pinned = np.ascontiguousarray(fixed).view(np.uint8)
    else:
        pinned = np.zeros((0, 0, 0), dtype=np.uint8)
    dir_sets = np.array(
        [sum(1 << _k.DIRECTIONS.index(d) for d in dirs) for dirs in METHODS[method]], dtype=np.int64
    )
    return vol, pinned, dir_sets, np.zeros(arr.shape, dtype=bool)


def _pattern_of(neighbourhood) -> int:
    nb = np.asarray(neighbourhood)
    if nb.shape != (3, 3, 3):
        raise ValueError(f"is_simple requires a 3x3x3 neighbourhood, got shape {nb.shape}")
    bits = (nb != 0).transpose(2, 1, 0).reshape(-1)  # bit k = x + 3 y + 9 z
    return int(np.dot(bits.astype(np.int64), 1 << np.arange(27, dtype=np.int64)))


def is_simple(neighbourhood) -> bool:
    """Whether the centre of a 3x3x3 neighbourhood is a simple point.

    A point is simple (for 26-connected foreground and 6-connected background) if flipping it changes no
    topology: the foreground of N26*(p) is one 26-connected component and exactly one 6-connected background
    component of N18*(p) is 6-adjacent to p (Bertrand & Malandain 1994; Saha & Chaudhuri 1994).

    Parameters
    ----------
    neighbourhood : (3, 3, 3) array_like of bool
        The neighbourhood indexed ``[x, y, z]``; nonzero is foreground. The centre value is ignored.

    Returns
    -------
    bool

    Examples
    --------
    >>> nb = np.zeros((3, 3, 3), dtype=bool)
    >>> nb[1, 1, 0] = nb[1, 1, 1] = True   # the tip of a curve
    >>> is_simple(nb)
    True
    >>> nb[1, 1, 2] = True                 # the middle of a curve
    >>> is_simple(nb)
    False
    """
    return bool(_k.is_simple_pattern(_pattern_of(neighbourhood)))


def _padded(volume, name: str) -> np.ndarray:
    arr = _as_volume(volume, name)
    work = np.zeros(tuple(s + 2 for s in arr.shape), dtype=np.uint8)
    work[1:-1, 1:-1, 1:-1] = arr != 0
    return work


def count_neighbours(volume) -> np.ndarray:
    """Number of foreground 26-neighbours of every foreground voxel.

    Parameters
    ----------
    volume : (X, Y, Z) array_like of bool
        Nonzero is foreground; voxels outside the array count as background.

    Returns
    -------
    counts : (X, Y, Z) ndarray of uint8
        0 on background; on a skeleton, 1 marks an end point and 3 or more a junction.
    """
    work = _padded(volume, "count_neighbours")
    res = _k.count_neighbours_flat(work.reshape(-1), work.shape[1], work.shape[2])
    return res.reshape(work.shape)[1:-1, 1:-1, 1:-1].copy()


def simple_points(volume) -> np.ndarray:
    """Mask of the foreground voxels that are simple points (see :func:`is_simple`).

    Parameters
    ----------
    volume : (X, Y, Z) array_like of bool
        Nonzero is foreground; voxels outside the array count as background.

    Returns
    -------
    simple : (X, Y, Z) ndarray of bool
    """
    work = _padded(volume, "simple_points")
    res = _k.simple_points_flat(work.reshape(-1), work.shape[1], work.shape[2])
    return res.reshape(work.shape)[1:-1, 1:-1, 1:-1].view(bool).copy()
