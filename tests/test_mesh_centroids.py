"""The volume centroid of ``benchmarks/mesh_centroids.py``, on meshes whose centroids are known."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location("mesh_centroids", Path(__file__).parents[1] / "benchmarks" / "mesh_centroids.py")
mesh_centroids = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(mesh_centroids)


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (8, 3) and outward triangles (12, 3) of the axis-aligned box from ``lo`` to ``hi``."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return corners, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def test_a_boxs_volume_centroid_is_its_middle_and_a_slab_of_it_the_slabs():
    verts, tris = _box((0.1, 0.0, -0.2), (0.3, 0.4, 0.6))
    whole = mesh_centroids.volume_centroid(verts[tris], (0.0, 0.4), (0.1, 0.3), 0.01)
    np.testing.assert_allclose(whole, [0.2, 0.2, 0.2], atol=1e-9)
    bottom = mesh_centroids.volume_centroid(verts[tris], (0.0, 0.1), (0.1, 0.3), 0.01)
    np.testing.assert_allclose(bottom, [0.2, 0.05, 0.2], atol=1e-9)


def test_two_boxes_weigh_by_their_volumes_not_by_their_vertices():
    big, big_tris = _box((0.0, 0.0, 0.0), (0.2, 0.2, 0.4))
    small, small_tris = _box((0.0, 0.0, 0.5), (0.2, 0.2, 0.6))  # a quarter of the big one's volume, apart
    verts = np.vstack([big, small])
    tris = np.vstack([big_tris, small_tris + len(big)])
    volume = mesh_centroids.volume_centroid(verts[tris], (0.0, 0.2), (0.0, 0.2), 0.01)
    assert volume[2] == pytest.approx((0.2 * 4 + 0.55 * 1) / 5, abs=1e-9)  # the vertices' centroid is at 0.375
