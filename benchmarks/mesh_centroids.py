"""How far a body mesh's vertex centroids lie from its surface and volume centroids, at the head and the feet.

The shared captures' ground truth places the head and foot centres at centroids of the body mesh, and the
mesh (the Anny body model's template, MakeHuman topology) is meshed far more densely at the face and the
toes than elsewhere. A visual hull's centroid is a volume's. This prints, on the template's rest mesh, the
vertex centroid minus the area-weighted centroid and minus the volume centroid of the head (the top
``--head-depth`` metres) and of a foot (the bottom ``--foot-height`` metres on one side), and the area
centroid minus the volume centroid, in the mesh's own axes (+y up, +z forward), for the template with
toes and without. The volume is sampled on a ``--step`` grid: rays along z through the part, inside
between pairs of crossings of its surface.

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


def ray_crossings(triangles: np.ndarray, xy: np.ndarray) -> list[np.ndarray]:
    """For each ray along +z through ``xy`` (R, 2), the sorted z of its crossings with ``triangles`` (T, 3, 3)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    det = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    keep = np.abs(det) > 1e-15  # triangles seen edge-on from the rays are never crossed
    a, b, c, det = a[keep], b[keep], c[keep], det[keep]
    dx, dy = xy[:, None, 0] - c[None, :, 0], xy[:, None, 1] - c[None, :, 1]
    w1 = ((b[:, 1] - c[:, 1]) * dx + (c[:, 0] - b[:, 0]) * dy) / det
    w2 = ((c[:, 1] - a[:, 1]) * dx + (a[:, 0] - c[:, 0]) * dy) / det
    w3 = 1 - w1 - w2
    hit = (w1 >= 0) & (w2 >= 0) & (w3 >= 0)
    z = w1 * a[:, 2] + w2 * b[:, 2] + w3 * c[:, 2]
    return [np.sort(z[r][hit[r]]) for r in range(len(xy))]


def volume_centroid(triangles: np.ndarray, y_range: tuple[float, float], x_range: tuple[float, float], step: float) -> np.ndarray:
    """The centroid of the solid the closed surface ``triangles`` (T, 3, 3) bounds, between heights ``y_range``
    and across ``x_range``: rays along z on a grid of ``step``, inside between pairs of crossings."""
    xs = np.arange(x_range[0], x_range[1], step) + step / 2
    ys = np.arange(y_range[0], y_range[1], step) + step / 2
    xy = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    moment, volume = np.zeros(3), 0.0
    for start in range(0, len(xy), 256):  # chunks: rays x triangles at once
        rays = xy[start : start + 256]
        for (x, y), z in zip(rays, ray_crossings(triangles, rays)):
            inside = z[: len(z) // 2 * 2].reshape(-1, 2)  # (entry, exit) pairs
            length = inside[:, 1] - inside[:, 0]
            moment += [x * length.sum(), y * length.sum(), (length * inside.mean(axis=1)).sum()]
            volume += length.sum()
    return moment / volume


def part_masks(verts: np.ndarray, tris: np.ndarray, head_depth: float, foot_height: float) -> dict[str, tuple[np.ndarray, np.ndarray, tuple, tuple]]:
    """Per part (head; the +x foot): its vertices, its triangles (by centre), and its y and x ranges."""
    tri_centre = verts[tris].mean(axis=1)
    top, bottom = verts[:, 1].max(), verts[:, 1].min()
    head_y, foot_y = (top - head_depth, top), (bottom, bottom + foot_height)
    return {
        "head": (verts[:, 1] > head_y[0], tri_centre[:, 1] > head_y[0], head_y, (verts[:, 0].min(), verts[:, 0].max())),
        "foot": ((verts[:, 1] < foot_y[1]) & (verts[:, 0] > 0), (tri_centre[:, 1] < foot_y[1]) & (tri_centre[:, 0] > 0), foot_y, (0.0, verts[:, 0].max())),
    }


def offsets(verts: np.ndarray, tris: np.ndarray, head_depth: float, foot_height: float, step: float) -> dict[str, dict[str, np.ndarray]]:
    """Per part (head, the +x foot): vertex centroid minus area centroid, vertex minus volume centroid and
    area minus volume centroid (metres)."""
    out = {}
    tri_y = verts[tris][:, :, 1]
    for name, (vert_in, tri_in, y_range, x_range) in part_masks(verts, tris, head_depth, foot_height).items():
        vertex, area = centroids(verts, tris, vert_in, tri_in)
        near = tris[(tri_y.max(axis=1) > y_range[0]) & (tri_y.min(axis=1) < y_range[1])]  # those the part's rays can cross
        volume = volume_centroid(verts[near], y_range, x_range, step)
        out[name] = {"vertex - area": vertex - area, "vertex - volume": vertex - volume, "area - volume": area - volume}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--head-depth", type=float, default=0.20, help="the head: the top this many metres (default 0.20)")
    ap.add_argument("--foot-height", type=float, default=0.07, help="a foot: the bottom this many metres (default 0.07)")
    ap.add_argument("--step", type=float, default=0.002, help="grid of the volume's rays, metres (default 0.002)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--quiet", "anny", "-d", tmp], check=True)
        wheel = next(Path(tmp).glob("anny-*.whl"))
        with zipfile.ZipFile(wheel) as zf:
            meshes = {name: read_obj(zf.read(path).decode()) for name, path in TOPOLOGIES.items()}
    print(f"{wheel.name}: differences of centroids, mm (x left-right, y up, z forward)\n")
    print("| template | vertices | part | vertex - area | vertex - volume | area - volume |")
    print("|---|---|---|---|---|---|")
    for name, (verts, tris) in meshes.items():
        for part, diffs in offsets(verts, tris, args.head_depth, args.foot_height, args.step).items():
            cells = [", ".join(f"{1000 * c:+.0f}" for c in d) for d in diffs.values()]
            print(f"| {name} | {len(verts)} | {part} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
