"""The hull sketch tracking keeps per frame: it holds the hull, says what is outside, survives the log."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.hull.sketch import HullSketch, sketch_of
from hullpose.hull.volume import Volume


def _box_hull() -> Volume:
    occ = np.zeros((40, 30, 50), bool)
    occ[10:25, 5:20, 8:41] = True  # a box of voxels 10-24, 5-19, 8-40
    return Volume(occ, np.array([1.0, -2.0, 0.5]), 0.01)


def test_the_sketch_holds_the_hull_and_not_much_more():
    hull = _box_hull()
    sketch = sketch_of(hull, cell=3)
    assert sketch.shape == (14, 10, 17)
    inside = hull.to_world(np.argwhere(hull.occupancy).astype(float))
    assert sketch.contains(inside).all()
    # outside the box by more than a cell: out; the cells are 3 voxels, so the box grows by at most 2
    far = hull.to_world(np.array([[5.0, 12, 20], [30.0, 12, 20], [17.0, 12, 2], [17.0, 12, 46], [17.0, 25, 20]]))
    assert not sketch.contains(far).any()
    near = hull.to_world(np.array([[26.0, 12, 20]]))  # voxel 26 shares a cell (24-26) with the box's last voxel
    assert sketch.contains(near).all()
    assert not sketch.contains(np.array([[100.0, 100.0, 100.0]])).any()  # off the grid
    assert sketch.contains(np.zeros((2, 7, 3))).shape == (2, 7)


def test_the_sketch_survives_the_log():
    sketch = sketch_of(_box_hull())
    back = HullSketch.from_log(sketch.to_log())
    np.testing.assert_array_equal(back.occupancy(), sketch.occupancy())
    np.testing.assert_array_equal(back.origin, sketch.origin)
    assert (back.voxel, back.cell, back.shape) == (sketch.voxel, sketch.cell, sketch.shape)
    assert HullSketch.from_log(None) is None
    assert len(sketch.to_log()["bits"]) < 200  # a box compresses to little


@pytest.mark.parametrize("damage", [
    lambda r: r.pop("bits"),
    lambda r: r.update(bits="not base64!"),
    lambda r: r.update(bits="AAAA"),  # not zlib
    lambda r: r.update(shape=[0, 3, 3]),
    lambda r: r.update(shape=[400, 400, 400]),  # more cells than the bits hold
    lambda r: r.update(voxel=-1.0),
])
def test_a_damaged_sketch_is_a_clear_error(damage):
    record = sketch_of(_box_hull()).to_log()
    damage(record)
    with pytest.raises(ValueError, match="damaged hull sketch"):
        HullSketch.from_log(record)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_thinnings_lists_pool_to_the_same_cells_as_the_grid(seed):
    from scipy.ndimage import binary_opening

    from hullpose.skeleton.thinning import thin_listed

    rng = np.random.default_rng(seed)
    occ = binary_opening(rng.random((37, 29, 44)) < 0.55, iterations=1)  # ragged blobs, thin bits and holes
    occ[5:25, 4:20, 10:35] = True  # and a solid block, whose inner cells hold no surface voxel
    hull = Volume(occ, np.zeros(3), 0.01)
    listed = thin_listed(occ)
    full, fast = sketch_of(hull), sketch_of(hull, listed=(listed.surface, listed.even))
    np.testing.assert_array_equal(fast.occupancy(), full.occupancy())
    assert full.occupancy().any() and not full.occupancy().all()
    for part in (listed.surface, listed.even):  # neither list alone is enough
        assert not np.array_equal(sketch_of(hull, listed=(part,)).occupancy(), full.occupancy())
