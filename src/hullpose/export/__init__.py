"""Exports of a result folder to other tools' formats: BVH (animation), TRC (OpenSim), C3D (biomechanics)
and CSV (tables).

BVH animates the skeleton: ``OUT/skeleton.json`` (the tracked motion) when the result has one, else a
skeleton fitted to ``keypoints3d.json`` (:mod:`hullpose.export.fit`). TRC, C3D and CSV are marker formats
and take ``keypoints3d.json`` as it is. Each module's docstring gives its axes, units and gaps; every
file is written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from hullpose.errors import HullposeError
from hullpose.export._common import Markers, frame_step, read_markers
from hullpose.export.bvh import write_bvh
from hullpose.export.c3d import write_c3d
from hullpose.export.csv_table import write_csv
from hullpose.export.fit import fit_motion, motion_of
from hullpose.export.trc import write_trc

#: The formats of ``hullpose export`` (each also its file suffix).
FORMATS: tuple[str, ...] = ("bvh", "trc", "c3d", "csv")

__all__ = ["FORMATS", "Markers", "export_result", "fit_motion", "read_markers", "write_bvh", "write_c3d", "write_csv", "write_trc"]


def export_result(out: Path, fmt: str, path: Path | None = None, *, fps: float | None = None, say: Callable[[str], None] = print) -> Path:
    """Export the result folder ``out`` as ``fmt`` to ``path`` (default ``OUT/motion.<fmt>``); returns the path.

    ``say`` gets the notes a user should read (e.g. that the skeleton was fitted here).
    """
    if fmt not in FORMATS:
        raise HullposeError(f"unknown export format {fmt!r} (known: {', '.join(FORMATS)})")
    out = Path(out)
    markers = read_markers(out, fps)
    path = Path(path) if path is not None else (out if out.is_dir() else out.parent) / f"motion.{fmt}"
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "bvh":
        motion = motion_of(out, markers, say)
        write_bvh(path, motion, frame_step(motion.frames) / markers.fps, units=markers.units, up=markers.up)
    else:
        {"trc": write_trc, "c3d": write_c3d, "csv": write_csv}[fmt](path, markers)
    return path
