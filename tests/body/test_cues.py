"""The hull's cues: exact nearest distances and ball queries over the surface voxels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hullpose.body.cues import SurfaceIndex, surface_voxels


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
    index, tree = SurfaceIndex(surf, cell), cKDTree(surf)
    np.testing.assert_array_equal(index.nearest_distance(queries), tree.query(queries, k=1)[0])


@pytest.mark.parametrize("radius", [0.5, 4.0, 9.3, 40.0])
def test_within_returns_the_ball_in_the_given_order(radius):
    surf = surface_voxels(_blob(7))
    tree, index = cKDTree(surf), SurfaceIndex(surf)
    for centre in (surf[10].astype(float), np.array([20.3, 25.1, 30.7]), np.array([-15.0, 3.0, 80.0])):
        want = surf[np.sort(np.asarray(tree.query_ball_point(centre, r=radius), int))]
        np.testing.assert_array_equal(index.within(centre, radius), want)


def test_an_empty_surface_is_infinitely_far():
    index = SurfaceIndex(np.zeros((0, 3), np.int64))
    assert np.all(np.isinf(index.nearest_distance(np.zeros((3, 3)))))
    assert len(index.within(np.zeros(3), 5.0)) == 0


@pytest.mark.parametrize("shape", [(9, 11, 13), (8, 8, 8), (3, 5, 17), (1, 1, 1)])
def test_subsample_is_the_even_voxels_in_c_order(shape):
    from hullpose.body.cues import surface_and_subsample

    occ = np.random.default_rng(sum(shape)).random(shape) < 0.6
    surf, sub = surface_and_subsample(occ)
    np.testing.assert_array_equal(sub, np.argwhere(occ[::2, ::2, ::2]) * 2)
    np.testing.assert_array_equal(surf, surface_voxels(occ))
