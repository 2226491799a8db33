"""Voxel volumes: the person's bounding box by frustum intersection, the adaptive isotropic grid, I/O.

Section 4.1 of the reference method: each silhouette's bounding rectangle is back-projected into a
frustum; the intersection of all frusta bounds the person, and its axis-aligned box becomes a grid of
isotropic voxels whose longest side has ``grid_height`` voxels (256 by default).

The grid's axes are the world's axes: ``occupancy[i, j, k]`` is the voxel centred at
``origin + voxel_size * (i, j, k)``.
"""

from __future__ import annotations

import struct
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection, QhullError

from hullpose.io.cameras import CameraGroup
from hullpose.errors import HullposeError, ReconstructionError
from hullpose.hull.silhouettes import Rect, bounding_rect

DEFAULT_GRID_HEIGHT = 256


#: What numpy's and zipfile's readers raise on a damaged .npz (a bad zip directory, a corrupt deflate stream,
#: an unknown compression method or zip version, a short read).
_DAMAGED_NPZ = (OSError, ValueError, KeyError, TypeError, EOFError, OverflowError, NotImplementedError,
                RuntimeError, struct.error, zipfile.BadZipFile, zlib.error)  # fmt: skip


@dataclass
class Volume:
    """A boolean voxel grid placed in the world.

    Attributes
    ----------
    occupancy : (X, Y, Z) ndarray of bool
        True where the voxel is inside the object.
    origin : (3,) ndarray
        World coordinates of the centre of voxel ``[0, 0, 0]``.
    voxel_size : float
        Edge length of a voxel, world units.
    """

    occupancy: np.ndarray
    origin: np.ndarray
    voxel_size: float
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.occupancy = np.asarray(self.occupancy, dtype=bool)
        if self.occupancy.ndim != 3:
            raise ValueError(f"occupancy must be a 3D array, got {self.occupancy.ndim}D")
        self.origin = np.asarray(self.origin, dtype=float).reshape(3)
        self.voxel_size = float(self.voxel_size)
        if self.voxel_size <= 0:
            raise ValueError(f"voxel_size must be positive, got {self.voxel_size}")

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.occupancy.shape  # type: ignore[return-value]

    @property
    def count(self) -> int:
        """Number of occupied voxels."""
        return int(self.occupancy.sum())

    @property
    def volume(self) -> float:
        """Occupied volume, world units cubed."""
        return self.count * self.voxel_size**3

    def to_world(self, ijk: np.ndarray) -> np.ndarray:
        """Voxel indices (N, 3) (float allowed) to world coordinates (N, 3)."""
        return self.origin + np.asarray(ijk, dtype=float) * self.voxel_size

    def to_voxel(self, xyz: np.ndarray) -> np.ndarray:
        """World coordinates (N, 3) to fractional voxel indices (N, 3)."""
        return (np.asarray(xyz, dtype=float) - self.origin) / self.voxel_size

    def contains(self, xyz: np.ndarray) -> np.ndarray:
        """For world points (N, 3): is the voxel they fall in occupied? (False outside the grid.)"""
        idx = np.rint(self.to_voxel(np.atleast_2d(xyz))).astype(int)
        inside = np.all((idx >= 0) & (idx < np.array(self.shape)), axis=1)
        out = np.zeros(len(idx), bool)
        out[inside] = self.occupancy[tuple(idx[inside].T)]
        return out

    def points(self) -> np.ndarray:
        """World coordinates (N, 3) of every occupied voxel centre."""
        return self.to_world(np.argwhere(self.occupancy))

    def with_occupancy(self, occupancy: np.ndarray, **meta) -> "Volume":
        """The same grid placement with other contents (e.g. the skeleton)."""
        return Volume(occupancy, self.origin.copy(), self.voxel_size, {**self.meta, **meta})

    # --- I/O -------------------------------------------------------------------------------------------
    def save(self, path: Path) -> None:
        """Save as ``.npz`` (occupancy bit-packed, origin, voxel_size, shape)."""
        np.savez_compressed(
            path,
            occupancy=np.packbits(self.occupancy.ravel()),
            shape=np.array(self.shape),
            origin=self.origin,
            voxel_size=np.array(self.voxel_size),
        )

    @classmethod
    def load(cls, path: Path) -> "Volume":
        """The volume :meth:`save` wrote; a :class:`HullposeError` naming the file if it is not one (a
        missing file stays a ``FileNotFoundError``)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                shape = tuple(int(v) for v in z["shape"])
                if len(shape) != 3 or min(shape) < 1:
                    raise ValueError(f"shape {shape}")
                occ = np.unpackbits(z["occupancy"])[: int(np.prod(shape))].reshape(shape).astype(bool)
                return cls(occ, np.asarray(z["origin"], float).reshape(3), float(z["voxel_size"]))
        except FileNotFoundError:
            raise
        except _DAMAGED_NPZ as exc:
            raise HullposeError(f"{path}: not a hullpose voxel volume (.npz): {_one_line(exc)}") from None

    def surface_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Marching-cubes surface of the occupied voxels: vertices (V, 3) in world units and faces (F, 3)."""
        from skimage.measure import marching_cubes

        if not self.occupancy.any():
            raise ReconstructionError("the volume is empty: no surface to mesh")
        padded = np.pad(self.occupancy, 1).astype(np.float32)
        verts, faces, _, _ = marching_cubes(padded, level=0.5)
        return self.to_world(verts - 1.0), faces


# --- bounding box by frustum intersection -------------------------------------------------------------------
def silhouette_rect(mask: np.ndarray, rect: Rect | None = None) -> tuple[float, float, float, float] | None:
    """Bounding rectangle ``(u0, v0, u1, v1)`` of a silhouette, widened by half a pixel; None if empty.

    ``rect``: its :func:`hullpose.hull.silhouettes.bounding_rect`, if known already.
    """
    x, y, w, h = bounding_rect(mask) if rect is None else rect
    if w == 0 or h == 0:
        return None
    return (x - 0.5, y - 0.5, x + w - 0.5, y + h - 0.5)


@dataclass
class BoxResult:
    """The bounding box of the person and what each camera contributed."""

    lo: np.ndarray
    hi: np.ndarray
    used: list[str]
    notes: list[str]


def bounding_box(cameras: CameraGroup, masks: list[np.ndarray], *, margin: float = 0.0, rects: list[Rect] | None = None) -> BoxResult:
    """Axis-aligned box of the intersection of the silhouettes' bounding-rectangle frusta.

    A camera whose silhouette is empty is left out (and said so in ``notes``); a side of a rectangle that
    touches the image border is not a bound (the person may go on outside the image) and is dropped.

    Parameters
    ----------
    margin : float
        Added on every side, world units.
    rects : list of (x, y, w, h), optional
        The masks' bounding rectangles, if known already.

    Raises
    ------
    ReconstructionError
        Fewer than two cameras see anything, or the frusta do not intersect in a bounded region.
    """
    rows, used, notes = _frustum_rows(cameras, masks, rects)
    if len(used) < 2:
        raise ReconstructionError(f"only {len(used)} camera(s) see the person; a visual hull needs at least 2")
    A = np.vstack(rows)
    # normalise each half-space so the LP is well conditioned
    A = A / np.linalg.norm(A[:, :3], axis=1, keepdims=True)
    box = _box_from_vertices(A)
    lo, hi = box if box is not None else _box_from_lps(A)
    if np.any(hi - lo <= 0):
        raise ReconstructionError("the cameras' frusta intersect in a degenerate (flat) region")
    return BoxResult(lo - margin, hi + margin, used, notes)


def _frustum_rows(cameras, masks: list[np.ndarray], rects: list[Rect] | None) -> tuple[list[np.ndarray], list[str], list[str]]:
    """The bounding half-spaces of each silhouette's rectangle frustum (the sides on the image border left
    out), for the cameras that see something, with their names and the notes of :func:`bounding_box`."""
    rows, used, notes = [], [], []
    for i, (cam, mask) in enumerate(zip(cameras, masks)):
        rect = silhouette_rect(mask, None if rects is None else rects[i])
        if rect is None:
            notes.append(f"camera {cam.name}: empty silhouette, not used for the bounding box")
            continue
        h, w = mask.shape
        planes = cam.frustum(rect)
        touch = [rect[0] <= 0, rect[2] >= w - 1, rect[1] <= 0, rect[3] >= h - 1]  # left, right, top, bottom
        if any(touch):
            sides = [s for s, t in zip(("left", "right", "top", "bottom"), touch) if t]
            notes.append(f"camera {cam.name}: silhouette touches the image border ({', '.join(sides)}); that side is not a bound")
        keep = [i for i in range(4) if not touch[i]] + [4]
        rows.append(planes[keep])
        used.append(cam.name)
    return rows, used, notes


def bounding_box_fused(
    cameras: CameraGroup,
    strict: list[np.ndarray],
    loose: list[np.ndarray],
    *,
    tolerance: int = 1,
    rects: list[Rect] | None = None,
    loose_rects: list[Rect] | None = None,
) -> BoxResult:
    """The box of the voxels :func:`hullpose.hull.carving.carve_fused` can keep: inside every camera's
    ``loose`` frustum and all but ``tolerance`` of the ``strict`` ones.

    With ``tolerance`` 1 that is the loose box cut to the union of the boxes of the strict frusta with one
    camera left out each: a camera unsure about a body part does not cut it, and shadows on the floor
    (loose in every camera, strict in none) do not widen the grid. (Larger tolerances: the loose box.)
    """
    box = bounding_box(cameras, loose, rects=loose_rects)
    rows = [r / np.linalg.norm(r[:, :3], axis=1, keepdims=True) for r in _frustum_rows(cameras, strict, rects)[0]]
    if tolerance != 1 or len(rows) < 3:
        return box
    x0 = _chebyshev_centre(np.vstack(rows))  # inside all strict frusta, so inside every one-left-out intersection
    if x0 is None:
        return box
    boxes = [_vertices_box(np.vstack(rows[:c] + rows[c + 1 :]), x0) for c in range(len(rows))]
    if any(b is None for b in boxes):  # some intersection is unbounded: the loose box bounds it
        return box
    lo = np.maximum(box.lo, np.min([b[0] for b in boxes], axis=0))
    hi = np.minimum(box.hi, np.max([b[1] for b in boxes], axis=0))
    return BoxResult(lo, hi, box.used, box.notes) if np.all(hi > lo) else box


def _box_from_vertices(A: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The axis-aligned box of the polytope ``A[:, :3] x + A[:, 3] <= 0`` (unit normals) from its vertices.

    The same box as the six linear programs of :func:`_box_from_lps` (each of those ends on a vertex; the
    extremes of a bounded polytope along the axes are vertices), at about a fifth of the cost: one LP for
    the Chebyshev centre (the point deepest inside, which qhull needs) and one ``HalfspaceIntersection``.
    Measured on the shared 8-camera captures (40 half-spaces): 6.2 ms for the six LPs, 1.0 ms for the
    Chebyshev LP, 0.07 ms for qhull; the boxes agree to 1e-16.

    Returns None unless the region is a bounded polytope with an interior (empty, flat, unbounded or a
    qhull failure): :func:`_box_from_lps` then decides, and names the problem, exactly as before.
    """
    x0 = _chebyshev_centre(A)
    return None if x0 is None else _vertices_box(A, x0)


def _chebyshev_centre(A: np.ndarray) -> np.ndarray | None:
    """The centre of the largest ball inside the polytope ``A[:, :3] x + A[:, 3] <= 0`` (unit normals), or
    None when it is empty, unbounded or (nearly) flat."""
    G, h = A[:, :3], -A[:, 3]
    res = linprog(
        [0.0, 0.0, 0.0, -1.0],  # maximise the radius r of a ball inside: G x + r <= h (unit normals)
        A_ub=np.hstack([G, np.ones((len(G), 1))]),
        b_ub=h,
        bounds=[(None, None)] * 3 + [(0, None)],
        method="highs",
    )
    if res.status != 0:
        return None  # infeasible, or balls of any size fit (unbounded)
    x0, r = res.x[:3], res.x[3]
    if not r > 1e-9 * max(1.0, float(np.abs(x0).max())):
        return None  # (nearly) flat: no point clearly inside
    return x0


def _vertices_box(A: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The box of the polytope ``A`` from its vertices (qhull), given a point ``x0`` strictly inside it;
    None when it is unbounded or qhull fails."""
    try:
        hs = HalfspaceIntersection(A, x0)
    except (QhullError, ValueError):
        return None
    # The region is bounded iff the interior point (the origin of the dual) is strictly inside the hull of
    # the dual points; an unbounded region also yields "vertices", on the wrong side of the origin's facets.
    if not np.all(hs.dual_equations[:, -1] < 0):
        return None
    v = hs.intersections
    if len(v) < 4 or not np.all(np.isfinite(v)):
        return None
    return v.min(axis=0), v.max(axis=0)


def _box_from_lps(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box by one linear program per side; raises :class:`ReconstructionError` when there is none."""
    lo, hi = np.zeros(3), np.zeros(3)
    for axis in range(3):
        for sign, target in ((1.0, lo), (-1.0, hi)):
            c = np.zeros(3)
            c[axis] = sign
            res = linprog(c, A_ub=A[:, :3], b_ub=-A[:, 3], bounds=[(None, None)] * 3, method="highs")
            if res.status == 2:
                raise ReconstructionError("the cameras' frusta do not intersect: check the calibration (or the silhouettes)")
            if res.status == 3:
                raise ReconstructionError("the cameras' frusta intersect in an unbounded region: too few cameras see the person from different sides")
            if res.status != 0:
                raise ReconstructionError(f"bounding-box linear program failed: {res.message}")
            target[axis] = res.x[axis]
    return lo, hi


def grid_for_box(lo: np.ndarray, hi: np.ndarray, grid_height: int = DEFAULT_GRID_HEIGHT) -> tuple[np.ndarray, float, tuple[int, int, int]]:
    """Isotropic grid over a box: the longest side gets ``grid_height`` voxels.

    Returns the centre of voxel [0, 0, 0], the voxel size and the grid shape; voxel centres cover the box.
    """
    if grid_height < 8:
        raise ValueError(f"grid_height must be at least 8, got {grid_height}")
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = hi - lo
    voxel = float(ext.max() / grid_height)
    shape = tuple(int(max(1, np.ceil(e / voxel - 1e-9))) for e in ext)
    centre = (lo + hi) / 2
    origin = centre - voxel * (np.array(shape) - 1) / 2
    return origin, voxel, shape  # type: ignore[return-value]


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line (or its type's name if it has none)."""
    return " ".join(str(exc).split()) or type(exc).__name__
