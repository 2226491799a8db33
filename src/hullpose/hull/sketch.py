"""A frame's hull kept small for tracking: its occupancy on a grid of cells a few voxels wide.

The visual hull holds the body, so a limb's bones lie inside it. Tracking works on the gathered frames,
long after their hulls are gone, so each frame keeps its hull pooled onto cubes of :data:`SKETCH_CELL`
voxels (a cell is occupied when any voxel in it is: the sketch holds the hull), bit-packed and
compressed: a few KB a frame in memory and in ``log.jsonl``.
"""

from __future__ import annotations

import base64
import zlib
from dataclasses import dataclass

import numpy as np

from hullpose.hull.volume import Volume

#: Side of the cells (voxels): 3 voxels is about 2 cm at the default grid, finer than a limb's width.
SKETCH_CELL = 3


@dataclass(frozen=True)
class HullSketch:
    """Hull occupancy on a coarse grid: cell (i, j, k) spans the voxels ``cell * (i, j, k)`` onwards of a
    hull whose voxel (0, 0, 0) is centred at ``origin`` with side ``voxel`` (world units)."""

    origin: np.ndarray  # (3,)
    voxel: float
    cell: int
    shape: tuple[int, int, int]
    packed: bytes  # zlib of np.packbits of the (shape) occupancy, C order

    def occupancy(self) -> np.ndarray:
        """The (shape) boolean cells."""
        raw = zlib.decompress(self.packed)
        cells = int(np.prod(self.shape))
        if len(raw) != -(-cells // 8):
            raise ValueError(f"{len(raw)} bytes of bits for {cells} cells")
        return np.unpackbits(np.frombuffer(raw, np.uint8), count=cells).astype(bool).reshape(self.shape)

    def contains(self, points: np.ndarray, occupancy: np.ndarray | None = None) -> np.ndarray:
        """Whether each of ``points`` (..., 3 world) falls in an occupied cell (``occupancy``: the cells,
        when already unpacked)."""
        occ = self.occupancy() if occupancy is None else occupancy
        pts = np.asarray(points, float)
        idx = np.rint((pts - self.origin) / self.voxel).astype(np.int64) // self.cell  # the nearest voxel's cell
        ok = np.all((idx >= 0) & (idx < np.array(self.shape)), axis=-1)
        out = np.zeros(pts.shape[:-1], bool)
        out[ok] = occ[tuple(idx[ok].T)]
        return out

    def to_log(self) -> dict:
        return {
            "origin": [float(v) for v in self.origin],
            "voxel": float(self.voxel),
            "cell": int(self.cell),
            "shape": list(self.shape),
            "bits": base64.b64encode(self.packed).decode("ascii"),
        }

    @classmethod
    def from_log(cls, record: dict | None) -> "HullSketch | None":
        """The sketch :meth:`to_log` wrote (None for None); ValueError for a damaged one."""
        if record is None:
            return None
        try:
            sketch = cls(
                np.asarray(record["origin"], float).reshape(3),
                float(record["voxel"]),
                int(record["cell"]),
                tuple(int(n) for n in record["shape"]),
                base64.b64decode(record["bits"].encode("ascii"), validate=True),
            )
            if len(sketch.shape) != 3 or min(sketch.shape) < 1 or sketch.cell < 1 or not sketch.voxel > 0:
                raise ValueError("bad shape, cell or voxel")
            sketch.occupancy()
        except (KeyError, TypeError, AttributeError, zlib.error, ValueError) as exc:
            raise ValueError(f"damaged hull sketch: {exc}") from None
        return sketch


def sketch_of(hull: Volume, cell: int = SKETCH_CELL, *, listed: tuple[np.ndarray, np.ndarray] | None = None) -> HullSketch:
    """The hull pooled onto cubes of ``cell`` voxels (any voxel occupied: the cell is).

    ``listed``: the hull's surface voxels (those with a background 6-neighbour) and its voxels whose three
    indices are even, (N, 3) each, as the thinning lists them (:class:`~hullpose.skeleton.thinning.Thinned`);
    they pool to the same cells, in a fraction of the time a scan of the grid takes. (A cell holding a hull
    voxel v holds an even voxel e; walking from v to e along the axes stays in the cell, and either
    reaches e inside the hull or leaves it from a surface voxel.)
    """
    shape = tuple(-(-n // cell) for n in hull.occupancy.shape)
    pooled = np.zeros(shape, bool)
    if listed is not None:
        for voxels in listed:
            idx = np.asarray(voxels, np.int64).reshape(-1, 3) // cell
            pooled[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    else:
        occ = np.asarray(hull.occupancy, bool)
        for dx in range(cell):
            for dy in range(cell):
                for dz in range(cell):
                    part = occ[dx::cell, dy::cell, dz::cell]
                    pooled[: part.shape[0], : part.shape[1], : part.shape[2]] |= part
    packed = zlib.compress(np.packbits(pooled.reshape(-1)).tobytes(), 6)
    return HullSketch(np.asarray(hull.origin, float).copy(), float(hull.voxel_size), cell, shape, packed)
