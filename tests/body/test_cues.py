"""The hull's cues: its surface and subsampled voxels."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.body.cues import surface_voxels


@pytest.mark.parametrize("shape", [(9, 11, 13), (8, 8, 8), (3, 5, 17), (1, 1, 1)])
def test_subsample_is_the_even_voxels_in_c_order(shape):
    from hullpose.body.cues import surface_and_subsample

    occ = np.random.default_rng(sum(shape)).random(shape) < 0.6
    surf, sub = surface_and_subsample(occ)
    np.testing.assert_array_equal(sub, np.argwhere(occ[::2, ::2, ::2]) * 2)
    p = np.pad(occ, 1)  # an independent reference: occupied with an empty (or off-grid) 6-neighbour
    inner = np.ones_like(occ)
    for axis in range(3):
        for step in (1, -1):
            inner &= np.roll(p, step, axis=axis)[1:-1, 1:-1, 1:-1]
    np.testing.assert_array_equal(surf, np.argwhere(occ & ~inner))
    np.testing.assert_array_equal(surface_voxels(occ), surf)
