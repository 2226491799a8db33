"""How far a body mesh's vertex centroids lie from its surface centroids, at the head and the feet.

The shared captures' ground truth places the head and foot centres at centroids of the body mesh, and the
mesh (the Anny body model's template, MakeHuman topology) is meshed far more densely at the face and the
toes than elsewhere. A visual hull's centroid is a volume's, nearer the surface (area) centroid. This
prints, on the template's rest mesh, the vertex centroid minus the area-weighted centroid of the head (the
top ``--head-depth`` metres) and of a foot (the bottom ``--foot-height`` metres on one side), in the
mesh's own axes (+y up, +z forward), for the template with toes and without.

Run: ``python benchmarks/mesh_centroids.py``. It downloads the ``anny`` wheel from PyPI with pip (about
50 MB, into a temporary folder; nothing is installed) and reads its OBJ files.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

TOPOLOGIES = {"with toes": "anny/data/topology/legacy_default.obj", "no toes": "anny/data/topology/notoes.obj"}


def read_obj(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangles (T, 3) of an OBJ file's text (polygons fanned into triangles)."""
    verts, tris = [], []
    for line in text.splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            idx = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
            tris += [[idx[0], idx[i], idx[i + 1]] for i in range(1, len(idx) - 1)]
    return np.array(verts), np.array(tris)


def centroids(verts: np.ndarray, tris: np.ndarray, vert_in: np.ndarray, tri_in: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertex centroid of the vertices ``vert_in`` and the area centroid of the triangles ``tri_in``."""
    p = verts[tris[tri_in]]
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / 2
    return verts[vert_in].mean(axis=0), (p.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()


def offsets(verts: np.ndarray, tris: np.ndarray, head_depth: float, foot_height: float) -> dict[str, np.ndarray]:
    """Vertex centroid minus area centroid (metres) of the head and of the +x foot."""
    tri_centre = verts[tris].mean(axis=1)
    top, bottom = verts[:, 1].max(), verts[:, 1].min()
    parts = {
        "head": (verts[:, 1] > top - head_depth, tri_centre[:, 1] > top - head_depth),
        "foot": ((verts[:, 1] < bottom + foot_height) & (verts[:, 0] > 0), (tri_centre[:, 1] < bottom + foot_height) & (tri_centre[:, 0] > 0)),
    }
    return {name: np.subtract(*centroids(verts, tris, v, t)) for name, (v, t) in parts.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--head-depth", type=float, default=0.20, help="the head: the top this many metres (default 0.20)")
    ap.add_argument("--foot-height", type=float, default=0.07, help="a foot: the bottom this many metres (default 0.07)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--quiet", "anny", "-d", tmp], check=True)
        wheel = next(Path(tmp).glob("anny-*.whl"))
        with zipfile.ZipFile(wheel) as zf:
            meshes = {name: read_obj(zf.read(path).decode()) for name, path in TOPOLOGIES.items()}
    print(f"{wheel.name}: vertex centroid - area centroid, mm (x left-right, y up, z forward)\n")
    print("| template | vertices | head x, y, z | foot x, y, z |")
    print("|---|---|---|---|")
    for name, (verts, tris) in meshes.items():
        off = offsets(verts, tris, args.head_depth, args.foot_height)
        cells = [", ".join(f"{1000 * c:+.0f}" for c in off[part]) for part in ("head", "foot")]
        print(f"| {name} | {len(verts)} | {cells[0]} | {cells[1]} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
