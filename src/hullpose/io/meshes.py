"""Mesh and point-cloud files that Blender, MeshLab and Open3D open: PLY (binary little-endian or ASCII) and OBJ.

Coordinates are written as given (world units, usually metres); nothing is rescaled or re-oriented.
Faces are triangles (or any polygons of one size) indexing the vertex array from 0.

Axis legend: V vertices, F faces, N points.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["write_ply_mesh", "write_ply_points", "write_obj"]


def _vertices(verts, name: str = "verts") -> np.ndarray:
    v = np.asarray(verts, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{name} must be an (N, 3) array, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return v


def _faces(faces, n_verts: int) -> np.ndarray:
    f = np.asarray(faces)
    if f.size == 0:
        return np.zeros((0, 3), np.int64)
    if f.ndim != 2 or f.shape[1] < 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be an (F, 3) integer array, got shape {f.shape} of {f.dtype}")
    if f.min() < 0 or f.max() >= n_verts:
        raise ValueError(f"faces index vertices {f.min()}..{f.max()}, but there are only {n_verts} vertices")
    return f.astype(np.int64)


def _ply_header(fmt: str, elements: list[str]) -> bytes:
    lines = ["ply", f"format {fmt} 1.0", "comment written by hullpose", *elements, "end_header"]
    return ("\n".join(lines) + "\n").encode("ascii")


def write_ply_mesh(path: str | Path, verts, faces, *, binary: bool = True) -> Path:
    """Write a triangle mesh as PLY.

    Parameters
    ----------
    path : path
        Output file (``.ply``).
    verts : (V, 3) array_like of float
        Vertex positions, written as float32.
    faces : (F, K) array_like of int
        Vertex indices of each face (K = 3 for the meshes of :meth:`hullpose.hull.volume.Volume.surface_mesh`).
    binary : bool
        Binary little-endian (compact, the default) or ASCII.

    Returns
    -------
    Path
    """
    v = _vertices(verts)
    f = _faces(faces, len(v))
    k = f.shape[1]
    path = Path(path)
    elements = [
        f"element vertex {len(v)}",
        "property float x",
        "property float y",
        "property float z",
        f"element face {len(f)}",
        "property list uchar int vertex_indices",
    ]
    if binary:
        header = _ply_header("binary_little_endian", elements)
        vert_bytes = v.astype("<f4").tobytes()
        rec = np.empty(len(f), dtype=[("n", "u1"), ("idx", "<i4", (k,))])
        rec["n"] = k
        rec["idx"] = f
        with open(path, "wb") as fh:
            fh.write(header)
            fh.write(vert_bytes)
            fh.write(rec.tobytes())
    else:
        header = _ply_header("ascii", elements)
        with open(path, "wb") as fh:
            fh.write(header)
            np.savetxt(fh, v.astype(np.float32), fmt="%.7g")
            np.savetxt(fh, np.hstack([np.full((len(f), 1), k), f]), fmt="%d")
    return path


def write_ply_points(path: str | Path, points, *, binary: bool = True) -> Path:
    """Write a point cloud (e.g. skeleton voxel centres) as PLY with only a vertex element.

    Parameters
    ----------
    path : path
        Output file (``.ply``).
    points : (N, 3) array_like of float
        Point positions, written as float32.
    binary : bool
        Binary little-endian (the default) or ASCII.

    Returns
    -------
    Path
    """
    p = _vertices(points, "points")
    path = Path(path)
    elements = [f"element vertex {len(p)}", "property float x", "property float y", "property float z"]
    with open(path, "wb") as fh:
        if binary:
            fh.write(_ply_header("binary_little_endian", elements))
            fh.write(p.astype("<f4").tobytes())
        else:
            fh.write(_ply_header("ascii", elements))
            np.savetxt(fh, p.astype(np.float32), fmt="%.7g")
    return path


def write_obj(path: str | Path, verts, faces) -> Path:
    """Write a mesh as Wavefront OBJ (text; ``v x y z`` lines then 1-based ``f a b c`` lines).

    Parameters
    ----------
    path : path
        Output file (``.obj``).
    verts : (V, 3) array_like of float
        Vertex positions.
    faces : (F, K) array_like of int
        0-based vertex indices of each face.

    Returns
    -------
    Path
    """
    v = _vertices(verts)
    f = _faces(faces, len(v))
    path = Path(path)
    with open(path, "w") as fh:
        fh.write(f"# written by hullpose: {len(v)} vertices, {len(f)} faces\n")
        np.savetxt(fh, v, fmt="v %.7g %.7g %.7g")
        np.savetxt(fh, f + 1, fmt="f" + " %d" * f.shape[1])
    return path
