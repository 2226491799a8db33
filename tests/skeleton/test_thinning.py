"""Tests of hullpose.skeleton.thinning: topology preservation, thinness, shapes with known skeletons, the simple-point test."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from scipy import ndimage as ndi
from skimage.measure import euler_number

from hullpose.skeleton import _thinning_kernels as kernels
from hullpose.skeleton import thinning
from hullpose.skeleton.thinning import METHODS, count_neighbours, is_simple, simple_points, thin

METHOD_NAMES = sorted(METHODS)
FULL = np.ones((3, 3, 3), dtype=bool)  # 26-connectivity
FACE = ndi.generate_binary_structure(3, 1)  # 6-connectivity


# --- independent references ---------------------------------------------------------------------------------


def topology(vol: np.ndarray) -> tuple[int, int, int]:
    """(26-connected foreground components, 6-connected background components, Euler characteristic)."""
    vol = np.pad(vol.astype(bool), 1)
    n_fg = ndi.label(vol, FULL)[1]
    n_bg = ndi.label(~vol, FACE)[1]
    return n_fg, n_bg, int(euler_number(vol, connectivity=3))


def is_simple_local_ref(nb: np.ndarray) -> bool:
    """Bertrand-Malandain characterisation, with scipy labelling instead of bit tricks."""
    fg = nb.astype(bool).copy()
    fg[1, 1, 1] = False
    if ndi.label(fg, FULL)[1] != 1:
        return False
    n18 = np.array([[[1 <= abs(a) + abs(b) + abs(c) <= 2 for c in (-1, 0, 1)] for b in (-1, 0, 1)] for a in (-1, 0, 1)])
    labels, _ = ndi.label(~fg & n18, FACE)
    faces = {labels[0, 1, 1], labels[2, 1, 1], labels[1, 0, 1], labels[1, 2, 1], labels[1, 1, 0], labels[1, 1, 2]}
    return len(faces - {0}) == 1


def is_simple_global_ref(nb: np.ndarray) -> bool:
    """Morgenthaler's definition: deleting p keeps the components, cavities and tunnels of the 3x3x3 set."""
    with_p = np.pad(nb.astype(bool), 1)
    with_p[2, 2, 2] = True
    without = with_p.copy()
    without[2, 2, 2] = False
    return topology(with_p) == topology(without)


# --- volumes ---------------------------------------------------------------------------------------------


def capsule(vol: np.ndarray, p0, p1, r: float) -> np.ndarray:
    """Set the voxels within `r` of the segment p0-p1 (voxel coordinates), in place."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    g = np.stack(np.meshgrid(*map(np.arange, vol.shape), indexing="ij"), axis=-1).astype(float)
    d = p1 - p0
    t = np.clip(((g - p0) @ d) / max(d @ d, 1e-12), 0.0, 1.0)
    vol |= np.linalg.norm(g - (p0 + t[..., None] * d), axis=-1) <= r
    return vol


def stick_figure() -> np.ndarray:
    """A 64-voxel-tall figure of capsules: torso, head, two arms out, two legs apart (5 extremities)."""
    vol = np.zeros((44, 16, 68), dtype=bool)
    c = (22, 8)
    capsule(vol, (*c, 30), (*c, 48), 4.5)  # torso
    capsule(vol, (*c, 49), (*c, 58), 3.5)  # neck and head
    for s in (-1, 1):
        capsule(vol, (c[0] + 2 * s, c[1], 30), (c[0] + 8 * s, c[1], 3), 3)  # leg
        capsule(vol, (c[0] + 3 * s, c[1], 46), (c[0] + 19 * s, c[1], 36), 2.5)  # arm
    return vol


def blobs(seed: int, shape=(12, 12, 12), n=4) -> np.ndarray:
    """A union of random boxes and balls: holes, cavities and touching parts happen."""
    rng = np.random.default_rng(seed)
    vol = np.zeros(shape, dtype=bool)
    g = np.indices(shape)
    for _ in range(n):
        lo = rng.integers(0, np.array(shape) - 2)
        hi = lo + rng.integers(2, 8, size=3)
        if rng.random() < 0.5:
            vol[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] ^= True  # xor carves holes too
        else:
            r = rng.uniform(1.5, 4)
            vol |= sum((g[i] - lo[i]) ** 2 for i in range(3)) <= r * r
    return vol


random_volumes = st.builds(
    lambda seed, density, shape: np.random.default_rng(seed).random(shape) < density,
    st.integers(0, 2**32 - 1),
    st.floats(0.05, 0.95),
    st.tuples(st.integers(1, 9), st.integers(1, 9), st.integers(1, 9)),
)
structured_volumes = st.builds(blobs, st.integers(0, 2**32 - 1))


def check_thinned(vol: np.ndarray, skel: np.ndarray) -> None:
    assert skel.shape == vol.shape and skel.dtype == np.bool_
    assert not (skel & ~vol).any(), "skeleton must be a subset of the input"
    assert topology(skel) == topology(vol)
    nb = count_neighbours(skel)
    assert not (simple_points(skel) & (nb != 1)).any(), "a simple non-end point survived"


# --- simple points -------------------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**26 - 1), st.sampled_from([0.2, 0.5, 0.8]), st.integers(0, 2**32 - 1))
def test_is_simple_matches_both_references(bits, density, seed):
    # Uniform bits alone are almost never simple; mix in density-biased patterns to hit both answers.
    rng = np.random.default_rng(seed)
    nb = rng.random((3, 3, 3)) < density if seed % 2 else ((bits >> np.arange(27)) & 1).reshape(3, 3, 3) > 0
    expected = is_simple_local_ref(nb)
    assert is_simple(nb) == expected
    assert is_simple_global_ref(nb) == expected


def test_is_simple_classic_cases():
    nb = np.zeros((3, 3, 3), dtype=bool)
    assert not is_simple(nb)  # isolated point
    nb[1, 1, 0] = True
    assert is_simple(nb)  # end of a curve
    nb[1, 1, 2] = True
    assert not is_simple(nb)  # middle of a curve
    full = np.ones((3, 3, 3), dtype=bool)
    assert not is_simple(full)  # interior point
    half = np.zeros((3, 3, 3), dtype=bool)
    half[:, :, :2] = True
    assert is_simple(half)  # flat surface point
    ring = np.zeros((3, 3, 3), dtype=bool)
    ring[:, :, 1] = True
    assert not is_simple(ring)  # deleting it would open a tunnel through the plate
    assert is_simple(half.astype(np.uint8))  # 0/1 input
    with pytest.raises(ValueError, match=r"3x3x3.*\(2, 2, 2\)"):
        is_simple(np.zeros((2, 2, 2)))


def test_is_simple_sample_of_all_patterns_against_reference():
    # A deterministic stride through all 2^26 patterns (centre excluded) complements hypothesis.
    rng = np.random.default_rng(1)
    for code in rng.choice(2**26, size=300, replace=False):
        bits = (int(code) >> np.arange(26)) & 1
        flat = np.insert(bits, 13, 1).astype(bool)
        nb = flat.reshape(3, 3, 3).transpose(2, 1, 0)  # bit k = x + 3 y + 9 z
        assert is_simple(nb) == is_simple_local_ref(nb)


def test_lookup_table_agrees_with_the_direct_test():
    patterns = np.random.default_rng(2).integers(0, 1 << 27, 200_000) & kernels.N26_MASK
    assert kernels.table_agrees(thinning.simple_table(), patterns)


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_thinning_with_and_without_the_table_is_identical(method):
    dir_sets = np.array(
        [sum(1 << kernels.DIRECTIONS.index(d) for d in dirs) for dirs in METHODS[method]], dtype=np.int64
    )
    for seed in range(5):
        work = np.pad(blobs(seed, shape=(16, 16, 16), n=6), 1).astype(np.uint8)
        a, b = work.copy(), work.copy()
        kernels.thin_flat(a.reshape(-1), *work.shape[1:], dir_sets, thinning.simple_table(), np.zeros(0, np.uint8))
        kernels.thin_flat(b.reshape(-1), *work.shape[1:], dir_sets, np.zeros(0, np.uint8), np.zeros(0, np.uint8))
        assert np.array_equal(a, b)


def test_corrupt_table_cache_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("HULLPOSE_CACHE_DIR", str(tmp_path))
    path = tmp_path / "simple26-v1.npy"
    good = thinning.simple_table()  # the process's table, from the normal cache
    bad = good.copy()
    bad[12345] ^= 0x10
    np.save(path, bad)
    thinning.simple_table.cache_clear()
    try:
        rebuilt = thinning.simple_table()
        assert np.array_equal(rebuilt, good)
        assert np.array_equal(np.load(path), good), "the cache file is replaced"
    finally:
        thinning.simple_table.cache_clear()


# --- topology and thinness properties ----------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(random_volumes, st.sampled_from(METHOD_NAMES))
def test_random_volumes_topology_preserved_and_fully_thinned(vol, method):
    check_thinned(vol, thin(vol, method=method))


@settings(max_examples=30, deadline=None)
@given(structured_volumes, st.sampled_from(METHOD_NAMES))
def test_structured_volumes_topology_preserved_and_fully_thinned(vol, method):
    skel = thin(vol, method=method)
    check_thinned(vol, skel)
    assert np.array_equal(thin(skel, method=method), skel), "thinning a skeleton again must change nothing"


@settings(max_examples=15, deadline=None)
@given(structured_volumes)
def test_both_methods_give_the_same_topology(vol):
    assert topology(thin(vol, method="2-subiteration")) == topology(thin(vol, method="6-subiteration")) == topology(vol)


# --- shapes with known skeletons ---------------------------------------------------------------------------


def assert_simple_curve(skel: np.ndarray, n_ends: int) -> np.ndarray:
    """One 26-component, no cycle, `n_ends` end points, and every other point on a 1-voxel-wide curve."""
    nb = count_neighbours(skel)[skel]
    assert topology(skel) == (1, 1, 1)
    assert (nb == 1).sum() == n_ends
    return nb


@pytest.mark.parametrize("method", METHOD_NAMES)
@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 1), (1, 1, 1), (1, -1, 1)])
def test_cylinder_thins_to_its_axis(method, axis):
    vol = np.zeros((36, 36, 36), dtype=bool)
    d = np.array(axis, float) / np.linalg.norm(axis)
    centre = np.array([17.5, 17.5, 17.5])
    capsule(vol, centre - 12 * d, centre + 12 * d, 4)
    skel = thin(vol, method=method)
    nb = assert_simple_curve(skel, n_ends=2)
    assert (nb <= 2).all(), "one voxel wide"
    pts = np.argwhere(skel) - centre
    along = pts @ d
    off_axis = np.linalg.norm(pts - along[:, None] * d, axis=1)
    assert off_axis.max() <= 1.5
    assert along.max() - along.min() >= 24 - 2 * 4  # the 24-voxel axis, less at most a radius at each end


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_square_bar_is_one_voxel_wide(method):
    vol = np.zeros((10, 10, 30), dtype=bool)
    vol[2:7, 3:7, 2:28] = True
    skel = thin(vol, method=method)
    nb = assert_simple_curve(skel, n_ends=2)
    assert (nb <= 2).all()
    assert np.bincount(np.argwhere(skel)[:, 2]).max() <= 2  # at most a diagonal step per slice


def torus(ring: float, tube: float) -> np.ndarray:
    m = int(np.ceil(ring + tube)) + 2
    g = np.indices((2 * m, 2 * m, int(2 * tube) + 4)).astype(float)
    x, y, z = g[0] - (m - 0.5), g[1] - (m - 0.5), g[2] - (g.shape[3] - 1) / 2
    return (np.hypot(x, y) - ring) ** 2 + z**2 <= tube**2


def assert_closed_loop(vol: np.ndarray, skel: np.ndarray, ring: float) -> None:
    assert topology(skel) == topology(vol) == (1, 1, 0)  # one component, no cavity, one tunnel
    assert (count_neighbours(skel)[skel] == 2).all(), "a closed curve: no ends, no branches"
    m = (vol.shape[0] - 1) / 2
    radius = np.hypot(*(np.argwhere(skel)[:, :2] - m).T)
    assert np.all(np.abs(radius - ring) <= 1.5)


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_torus_thins_to_a_closed_loop(method):
    vol = torus(16, 5)
    assert_closed_loop(vol, thin(vol, method=method), 16)


@pytest.mark.parametrize(
    "method",
    [
        pytest.param(
            "2-subiteration",
            marks=pytest.mark.xfail(
                strict=True,
                reason="known: the 2-subiteration scheme peels the {U,N,E} and {D,S,W} diagonals unevenly and "
                "leaves short spurs on some tubes (here two 1-voxel spurs); the 6-subiteration scheme does not",
            ),
        ),
        "6-subiteration",
    ],
)
def test_small_torus_thins_to_a_closed_loop(method):
    vol = torus(10, 4)
    assert_closed_loop(vol, thin(vol, method=method), 10)


@pytest.mark.parametrize("method", METHOD_NAMES)
@pytest.mark.parametrize("size", [(6, 6, 6), (9, 9, 9), (8, 11, 7)])
def test_box_thins_to_a_point_or_short_segment(method, size):
    vol = np.zeros(tuple(s + 4 for s in size), dtype=bool)
    vol[2:-2, 2:-2, 2:-2] = True
    skel = thin(vol, method=method)
    assert topology(skel) == (1, 1, 1)
    assert skel.sum() <= max(size) // 2 + 1
    assert (count_neighbours(skel)[skel] <= 2).all()


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_stick_figure_thins_to_a_tree_with_five_ends(method):
    vol = stick_figure()
    skel = thin(vol, method=method)
    assert topology(skel) == (1, 1, 1)  # a tree: connected, no cycle, no cavity
    nb = count_neighbours(skel)
    ends = np.argwhere(skel & (nb == 1))
    assert len(ends) == 5
    # one end per extremity: head top, two hands, two feet
    head = ends[ends[:, 2] > 50]
    feet = ends[ends[:, 2] < 10]
    hands = ends[(ends[:, 2] >= 10) & (ends[:, 2] <= 50)]
    assert len(head) == 1 and len(feet) == 2 and len(hands) == 2
    assert sorted(np.sign(feet[:, 0] - 22)) == [-1, 1] and sorted(np.sign(hands[:, 0] - 22)) == [-1, 1]


# --- API and edge cases --------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHOD_NAMES)
@pytest.mark.parametrize("dtype", [bool, np.uint8, np.int32, np.float64])
def test_dtypes_and_input_not_modified(method, dtype):
    vol = blobs(7).astype(dtype)
    before = vol.copy()
    skel = thin(vol, method=method)
    assert np.array_equal(vol, before)
    assert skel.dtype == np.bool_ and skel.shape == vol.shape
    assert np.array_equal(skel, thin(vol.astype(bool), method=method))


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_foreground_touching_the_array_border(method):
    vol = np.ones((5, 6, 20), dtype=bool)  # no background margin at all
    check_thinned(vol, thin(vol, method=method))


def test_non_contiguous_input():
    vol = np.asfortranarray(blobs(3))[::-1, :, ::2]
    assert np.array_equal(thin(vol), thin(np.ascontiguousarray(vol)))


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_empty_and_single_voxel(method):
    empty = np.zeros((4, 5, 6), dtype=bool)
    assert not thin(empty, method=method).any()
    assert thin(np.zeros((0, 3, 3), dtype=bool), method=method).shape == (0, 3, 3)
    one = empty.copy()
    one[2, 3, 4] = True
    assert np.array_equal(thin(one, method=method), one)
    pair = one.copy()
    pair[3, 4, 5] = True  # two end points of a 26-connected segment: nothing to delete
    assert np.array_equal(thin(pair, method=method), pair)


def test_errors_quote_what_was_received():
    with pytest.raises(ValueError, match=r"3D.*2D.*\(4, 4\)"):
        thin(np.ones((4, 4), dtype=bool))
    with pytest.raises(ValueError, match=r"4D"):
        thin(np.ones((2, 2, 2, 2), dtype=bool))
    with pytest.raises(ValueError, match=r"'lee'"):
        thin(np.ones((3, 3, 3), dtype=bool), method="lee")
    with pytest.raises(ValueError, match=r"2D"):
        count_neighbours(np.ones((3, 3)))


def test_count_neighbours():
    vol = np.zeros((3, 3, 3), dtype=bool)
    assert not count_neighbours(vol).any()
    full = np.ones((3, 3, 3), dtype=bool)
    counts = count_neighbours(full)
    assert counts[1, 1, 1] == 26 and counts[0, 0, 0] == 7 and counts[1, 0, 0] == 11
    ref = ndi.convolve(full.astype(int), np.ones((3, 3, 3), int), mode="constant") - 1
    assert np.array_equal(counts, ref)


def test_simple_points_matches_is_simple():
    vol = blobs(11, shape=(8, 8, 8))
    mask = simple_points(vol)
    padded = np.pad(vol, 1)
    for x, y, z in itertools.product(range(8), repeat=3):
        expected = bool(vol[x, y, z]) and is_simple(padded[x : x + 3, y : y + 3, z : z + 3])
        assert mask[x, y, z] == expected


def test_fixed_voxels_are_kept_with_a_branch_to_them():
    # a ball shrinks to a point; pinning one voxel on its surface keeps a curve out to it
    z, y, x = np.mgrid[:21, :21, :21]
    ball = (x - 10) ** 2 + (y - 10) ** 2 + (z - 10) ** 2 <= 64
    fixed = np.zeros_like(ball)
    fixed[10, 10, 18] = True
    skel = thin(ball, fixed=fixed)
    free = thin(ball)
    assert skel[10, 10, 18] and not free[10, 10, 18]
    assert skel.sum() > free.sum() >= 1
    assert ndi.label(skel, structure=np.ones((3, 3, 3)))[1] == 1
    assert euler_number(skel, connectivity=3) == euler_number(ball, connectivity=3)


def test_fixed_must_match_the_volume_shape():
    with pytest.raises(ValueError, match="fixed"):
        thin(np.ones((4, 4, 4), bool), fixed=np.ones((3, 3, 3), bool))


# --- the optimised kernel against a plain statement of the algorithm ------------------------------------------


@njit
def reference_thin_flat(img, ny, nz, dir_sets, fixed, fewest_first):
    """The thinning as first written, kept as the specification of its exact result: 0/1 voxels, the 27
    neighbours read one by one (x-fastest bits), list membership and anchors in separate arrays, the
    flood-fill simple test. Same arguments as ``kernels.thin_flat`` without the table; modifies `img`."""
    off = kernels.neighbour_offsets(ny, nz)
    off6 = np.array([1, -1, nz, -nz, ny * nz, -ny * nz])  # U, D, N, S, E, W
    n = img.size
    in_list = np.zeros(n, dtype=np.uint8)
    cand = np.empty(n, dtype=np.int64)
    ncand = 0
    for i in range(n):
        if img[i] and min([img[i + o] for o in off6]) == 0:
            cand[ncand] = i
            ncand += 1
            in_list[i] = 1
    marked = np.empty(n, dtype=np.int64)
    counts = np.empty(n, dtype=np.int64)
    visit = np.empty(n, dtype=np.int64)
    while True:
        deleted = 0
        for dirs in dir_sets:
            nmarked = 0
            keep = 0
            for j in range(ncand):
                i = cand[j]
                if img[i] == 0:
                    in_list[i] = 0
                    continue
                cand[keep] = i
                keep += 1
                border = False
                for d in range(6):
                    border |= (dirs >> d) & 1 == 1 and img[i + off6[d]] == 0
                if not border or (fixed.size and fixed[i]):
                    continue
                m = 0
                for k in range(27):
                    if k != 13 and img[i + off[k]]:
                        m |= 1 << k
                c = 0
                for k in range(27):
                    c += (m >> k) & 1
                if c != 1 and kernels.is_simple_pattern(m):
                    marked[nmarked] = i
                    counts[nmarked] = c
                    nmarked += 1
            ncand = keep
            nvisit = 0
            for c in range(28) if fewest_first else range(1):  # stable: by count, ties in list order
                for j in range(nmarked):
                    if counts[j] == c or not fewest_first:
                        visit[nvisit] = marked[j]
                        nvisit += 1
            for j in range(nvisit):
                i = visit[j]
                m = 0
                c = 0
                for k in range(27):
                    if k != 13 and img[i + off[k]]:
                        m |= 1 << k
                        c += 1
                if c == 1 or not kernels.is_simple_pattern(m):
                    continue
                img[i] = 0
                deleted += 1
                for d in range(6):
                    q = i + off6[d]
                    if img[q] and not in_list[q]:
                        cand[ncand] = q
                        ncand += 1
                        in_list[q] = 1
        if deleted == 0:
            return


def dir_sets_of(method: str) -> np.ndarray:
    return np.array([sum(1 << kernels.DIRECTIONS.index(d) for d in dirs) for dirs in METHODS[method]], np.int64)


def assert_same_as_reference(vol: np.ndarray, fixed: np.ndarray | None, method: str) -> None:
    work = np.pad(vol.astype(np.uint8), 1)
    pin = np.zeros(0, np.uint8) if fixed is None else np.pad(fixed.astype(np.uint8), 1).reshape(-1)
    ref = work.copy()
    reference_thin_flat(ref.reshape(-1), *work.shape[1:], dir_sets_of(method), pin, True)
    assert np.array_equal(thin(vol, method=method, fixed=fixed), ref[1:-1, 1:-1, 1:-1].astype(bool))
    for fewest_first in (True, False):
        ref = work.copy()
        reference_thin_flat(ref.reshape(-1), *work.shape[1:], dir_sets_of(method), pin, fewest_first)
        got = work.copy()
        table = thinning.simple_table()
        kernels.thin_flat(got.reshape(-1), *work.shape[1:], dir_sets_of(method), table, pin, fewest_first)
        assert np.array_equal(got, ref)


@settings(max_examples=40, deadline=None)
@given(st.one_of(random_volumes, structured_volumes), st.sampled_from(METHOD_NAMES), st.integers(0, 2**32 - 1))
def test_kernel_is_identical_to_the_reference(vol, method, seed):
    fixed = np.random.default_rng(seed).random(vol.shape) < 0.02 if seed % 2 else None
    assert_same_as_reference(vol, fixed, method)


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_kernel_is_identical_to_the_reference_on_a_stick_figure(method):
    vol = stick_figure()
    fixed = np.zeros_like(vol)
    fixed[22, 8, 57] = fixed[6, 8, 4] = True  # top of the head, a foot
    assert_same_as_reference(vol, None, method)
    assert_same_as_reference(vol, fixed, method)


def _transposed_chunks() -> np.ndarray:
    """For each 9-bit chunk q (bits 9q..9q+8) of a 27-bit pattern, the x <-> z transposed bits of its values."""
    out = np.zeros((3, 512), dtype=np.int64)
    for q in range(3):
        for v in range(512):
            for b in range(9):
                if (v >> b) & 1:
                    k = 9 * q + b
                    a, bb, c = k % 3, (k // 3) % 3, k // 9
                    out[q, v] |= 1 << (c + 3 * bb + 9 * a)
    return out


@njit
def _table_transpose_mismatches(table, chunks):
    bad = 0
    for idx in range(1 << 26):
        m = (idx & 0x1FFF) | ((idx >> 13) << 14)
        t = chunks[0, m & 511] | chunks[1, (m >> 9) & 511] | chunks[2, m >> 18]
        tidx = (t & 0x1FFF) | ((t >> 14) << 13)
        bad += ((table[idx >> 3] >> (idx & 7)) & 1) != ((table[tidx >> 3] >> (tidx & 7)) & 1)
    return bad


def test_table_is_symmetric_under_the_x_z_transposition():
    # The kernel packs neighbourhoods z-fastest and looks them up in the x-fastest table: exact iff the
    # table is invariant under transposing x and z, checked here over all 2^26 patterns.
    assert _table_transpose_mismatches(thinning.simple_table(), _transposed_chunks()) == 0


def test_row_codes_and_initial_candidates():
    vol = blobs(3, shape=(14, 11, 9), n=6)
    vol[0, 0, 0] = vol[-1, -1, -1] = True  # the box is the whole array
    fixed = np.random.default_rng(0).random(vol.shape) < 0.1
    u8 = vol.view(np.uint8)
    lo, hi, ext = kernels.bounding_box(u8)
    assert lo.tolist() == [0, 0, 0] and hi.tolist() == list(vol.shape)
    code, nfg = kernels.codes_from_volume(u8, fixed.view(np.uint8), lo, hi, ext)
    p = np.pad(vol, 1).astype(np.uint8)
    expected = np.zeros_like(p)
    expected[:, :, 1:] |= p[:, :, :-1]  # bit 0: the voxel below (z - 1)
    expected[:, :, :] |= p << 1  # bit 1: the voxel itself
    expected[:, :, :-1] |= p[:, :, 1:] << 2  # bit 2: the voxel above (z + 1)
    expected[1:-1, 1:-1, 1:-1] |= ((fixed & vol) * kernels.FIXED).astype(np.uint8)
    assert nfg == vol.sum()
    assert np.array_equal(code.reshape(p.shape), expected)
    cand, ncand = kernels.initial_candidates(code, p.shape[1], p.shape[2], nfg, lo, hi, ext)
    border = vol & ~ndi.binary_erosion(np.pad(vol, 1), FACE)[1:-1, 1:-1, 1:-1]
    assert np.array_equal(cand[:ncand], np.flatnonzero(np.pad(border, 1)))
    assert np.array_equal((code.reshape(p.shape) & kernels.IN_LIST) > 0, np.pad(border, 1))


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("seed", range(4))
def test_thin_listed_lists_the_surface_and_the_skeleton(method, seed):
    """The voxel lists the thinning finds on the way are the volume's surface (a background
    6-neighbour, the grid's faces counting as outside) and the skeleton's voxels, in C order."""
    from hullpose.body.cues import surface_voxels
    from hullpose.skeleton.thinning import thin_listed

    occ = np.random.default_rng(seed).random((11, 13, 17)) < 0.75
    occ[:, :, 0] = True  # touching a face of the grid
    occ[0] = False  # the foreground's box starting at an odd index
    anchors = np.zeros_like(occ)
    anchors[5, 6, 16] = occ[5, 6, 16]
    r = thin_listed(occ, method=method, fixed=anchors)
    np.testing.assert_array_equal(r.skeleton, thin(occ, method=method, fixed=anchors))
    np.testing.assert_array_equal(r.surface, surface_voxels(occ))
    np.testing.assert_array_equal(r.voxels, np.argwhere(r.skeleton))
    np.testing.assert_array_equal(r.even, np.argwhere(occ[::2, ::2, ::2]) * 2)
    empty = thin_listed(np.zeros((4, 4, 4), bool), method=method)
    assert empty.surface.shape == empty.voxels.shape == empty.even.shape == (0, 3) and not empty.skeleton.any()
