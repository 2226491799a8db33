"""The voxel index: exact nearest distances, ball queries and nearest-kind tests, against a k-d tree."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hullpose.body.cues import surface_voxels
from hullpose.body.voxel_index import VoxelIndex


def _blob(seed: int) -> np.ndarray:
    """A lumpy solid: a union of random balls in a 40x50x60 grid."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*(np.arange(n) for n in (40, 50, 60)), indexing="ij"), -1)
    occ = np.zeros((40, 50, 60), bool)
    for _ in range(6):
        c, r = rng.uniform([5, 5, 5], [35, 45, 55]), rng.uniform(4, 14)
        occ |= np.linalg.norm(g - c, axis=-1) < r
    return occ


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("cell", [1, 3, 6, 11])
def test_nearest_distance_equals_a_kd_tree_exactly(seed, cell):
    """Same numbers as scipy's cKDTree, for voxel queries inside and float queries anywhere (also outside
    the points' bounding box, where the cell search is clamped)."""
    surf = surface_voxels(_blob(seed))
    rng = np.random.default_rng(100 + seed)
    queries = np.concatenate([np.argwhere(_blob(seed))[::37].astype(float), rng.uniform(-30, 90, (300, 3))])
    index, tree = VoxelIndex(surf, cell), cKDTree(surf)
    np.testing.assert_array_equal(index.nearest_distance(queries), tree.query(queries, k=1)[0])


@pytest.mark.parametrize("radius", [0.5, 4.0, 9.3, 40.0])
def test_within_returns_the_ball_in_the_given_order(radius):
    surf = surface_voxels(_blob(7))
    tree, index = cKDTree(surf), VoxelIndex(surf)
    for centre in (surf[10].astype(float), np.array([20.3, 25.1, 30.7]), np.array([-15.0, 3.0, 80.0])):
        want = surf[np.sort(np.asarray(tree.query_ball_point(centre, r=radius), int))]
        np.testing.assert_array_equal(index.within(centre, radius), want)


def test_an_empty_surface_is_infinitely_far():
    index = VoxelIndex(np.zeros((0, 3), np.int64))
    assert np.all(np.isinf(index.nearest_distance(np.zeros((3, 3)))))
    assert len(index.within(np.zeros(3), 5.0)) == 0


@pytest.mark.parametrize("seed", range(3))
def test_nearest_kind_says_whether_the_nearest_point_is_of_the_kind(seed):
    """1 / 0 / 2 as a brute-force search over integer points says: the nearest of the kind strictly
    nearer than every other, another strictly nearer, or a tie between the kinds."""
    rng = np.random.default_rng(seed)
    points = rng.integers(0, 40, (300, 3))
    is_a = rng.random(300) < 0.1
    queries = np.concatenate([rng.integers(-5, 45, (2500, 3)), points[:50]])  # 2,550: the chunked path too
    d2 = ((queries[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    da, db = d2[:, is_a].min(axis=1), d2[:, ~is_a].min(axis=1)
    want = np.where(da < db, 1, np.where(da > db, 0, 2))
    for cell in (3, 10):
        np.testing.assert_array_equal(VoxelIndex(points, cell).nearest_kind(queries, is_a), want)
