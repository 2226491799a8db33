"""Camera model: projection against OpenCV, back-projection, centre, frusta, triangulation, validation, dicts."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hullpose.io.cameras import Camera, CameraGroup, check_rotation, look_at, up_vector
from hullpose.errors import CalibrationError

DIST5 = [-0.21, 0.07, 0.0013, -0.0021, -0.012]
DIST8 = [0.12, -0.05, 0.001, -0.002, 0.01, 0.03, -0.012, 0.004]
DISTS = {"none": None, "k4": DIST5[:4], "k5": DIST5, "rational8": DIST8}


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _camera(seed: int, dist=None, name="cam") -> Camera:
    rng = np.random.default_rng(seed)
    eye = rng.normal(size=3)
    eye *= rng.uniform(2.0, 6.0) / np.linalg.norm(eye)
    R, t = look_at(eye, rng.uniform(-0.3, 0.3, 3))
    fx = rng.uniform(400, 2000)
    K = np.array([[fx, 0.0, rng.uniform(300, 340)], [0.0, fx * rng.uniform(0.9, 1.1), rng.uniform(220, 260)], [0, 0, 1]])
    return Camera(name, K, dist, R, t, (640, 480))


def _points_in_view(cam: Camera, n: int, rng, spread: float = 0.6) -> np.ndarray:
    """World points in front of the camera whose undistorted normalised coordinates stay within ``spread``."""
    xy = rng.uniform(-spread, spread, (n, 2))
    z = rng.uniform(1.0, 8.0, n)
    pc = np.column_stack([xy * z[:, None], z])
    return (pc - cam.t) @ cam.R  # R^T (pc - t)


def _cv_project(cam: Camera, X: np.ndarray, dist) -> np.ndarray:
    d = np.zeros(5) if dist is None else np.asarray(dist, float)
    uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cv2.Rodrigues(cam.R)[0], cam.t, cam.K, d)
    return uv[:, 0, :]


# --- projection ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dist", list(DISTS.values()), ids=list(DISTS))
@pytest.mark.parametrize("seed", range(4))
def test_project_matches_opencv(dist, seed):
    cam = _camera(seed, dist)
    X = _points_in_view(cam, 200, np.random.default_rng(seed + 100))
    err = np.abs(cam.project(X) - _cv_project(cam, X, dist)).max()
    assert err < 1e-6


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    k=st.lists(st.floats(-0.3, 0.3), min_size=8, max_size=8),
    p=st.lists(st.floats(-0.01, 0.01), min_size=2, max_size=2),
)
def test_project_matches_opencv_hypothesis(seed, k, p):
    dist = [k[0], k[1], p[0], p[1], k[2], k[3], k[4], k[5]]
    cam = _camera(seed, dist)
    X = _points_in_view(cam, 20, np.random.default_rng(seed), spread=0.5)
    ref = _cv_project(cam, X, dist)
    assert np.abs(cam.project(X) - ref).max() < 1e-6


def test_project_known_answer():
    # camera at the origin looking down +z: pixel = (fx x/z + cx, fy y/z + cy)
    cam = Camera("a", [[100, 0, 50], [0, 200, 40], [0, 0, 1]], None, np.eye(3), np.zeros(3))
    uv = cam.project(np.array([[1.0, 2.0, 4.0], [0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(uv, [[75.0, 140.0], [50.0, 40.0]])
    # translation moves the world, not the camera: x_cam = R X + t
    cam2 = Camera("b", cam.K, None, np.eye(3), [0.0, 0.0, 2.0])
    np.testing.assert_allclose(cam2.project(np.array([[1.0, 2.0, 2.0]])), [[75.0, 140.0]])


def test_points_behind_the_camera_are_nan():
    cam = _camera(0)
    X = np.vstack([cam.center + 2 * cam.R[2], cam.center - 2 * cam.R[2], cam.center])  # in front, behind, at centre
    uv = cam.project(X)
    assert np.all(np.isfinite(uv[0]))
    assert np.all(np.isnan(uv[1:]))


def test_projection_matrix_agrees_without_distortion():
    cam = _camera(3)
    X = _points_in_view(cam, 30, np.random.default_rng(1))
    h = np.hstack([X, np.ones((len(X), 1))]) @ cam.P.T
    np.testing.assert_allclose(h[:, :2] / h[:, 2:], cam.project(X), atol=1e-8)


# --- back-projection and centre -------------------------------------------------------------------------
@pytest.mark.parametrize("dist", list(DISTS.values()), ids=list(DISTS))
def test_backproject_ray_passes_through_the_point(dist):
    cam = _camera(5, dist)
    X = _points_in_view(cam, 300, np.random.default_rng(2))
    rays = cam.backproject(cam.project(X))
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0, atol=1e-12)
    v = X - cam.center
    depth = np.linalg.norm(v, axis=1)
    # distance of X from the ray (centre, direction), relative to its distance from the camera
    off = np.linalg.norm(np.cross(rays, v), axis=1) / depth
    assert off.max() < 1e-9
    assert np.all(np.sum(rays * v, axis=1) > 0)  # the ray points towards X, not away


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k1=st.floats(-0.25, 0.25), k2=st.floats(-0.05, 0.05))
def test_project_backproject_round_trip_hypothesis(seed, k1, k2):
    cam = _camera(seed, [k1, k2, 0.0005, -0.0005, 0.0])
    X = _points_in_view(cam, 10, np.random.default_rng(seed), spread=0.5)
    rays = cam.backproject(cam.project(X))
    # re-project a point along each ray: it lands on the same pixel
    far = cam.center + rays * 3.0
    np.testing.assert_allclose(cam.project(far), cam.project(X), atol=1e-6)


def test_center_known_and_consistent():
    eye = np.array([1.0, -2.0, 3.0])
    R, t = look_at(eye, np.zeros(3))
    cam = Camera("a", np.diag([500.0, 500.0, 1.0]), None, R, t)
    np.testing.assert_allclose(cam.center, eye, atol=1e-12)
    np.testing.assert_allclose(cam.to_camera(cam.center[None])[0], 0.0, atol=1e-12)
    # look_at looks at the target: it projects to the principal point
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    cam = Camera("b", K, None, R, t)
    np.testing.assert_allclose(cam.project(np.zeros((1, 3))), [[320.0, 240.0]], atol=1e-9)
    # image y points down: a point above the target (+z up) is higher in the image
    assert cam.project(np.array([[0.0, 0.0, 0.5]]))[0, 1] < 240.0


def test_look_at_straight_down_is_a_rotation():
    R, t = look_at(np.array([0.0, 0.0, 5.0]), np.zeros(3))
    check_rotation(R)
    np.testing.assert_allclose(R[2], [0.0, 0.0, -1.0], atol=1e-12)


# --- frusta -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dist", [None, DIST5, DIST8], ids=["none", "k5", "rational8"])
def test_frustum_contains_the_rect_and_excludes_outside(dist):
    cam = _camera(7, dist)
    rect = (150.0, 100.0, 420.0, 330.0)
    planes = cam.frustum(rect)
    assert planes.shape == (5, 4)
    rng = np.random.default_rng(0)

    def inside(X):
        return np.all(X @ planes[:, :3].T + planes[:, 3] <= 1e-9, axis=1)

    def at_depths(px):
        rays = cam.backproject(px)
        s = rng.uniform(0.5, 20.0, len(px))[:, None]
        return cam.center + rays * s

    u0, v0, u1, v1 = rect
    # the rect's interior, its border and its corners
    px_in = np.column_stack([rng.uniform(u0, u1, 500), rng.uniform(v0, v1, 500)])
    border = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1], [(u0 + u1) / 2, v0], [u1, (v0 + v1) / 2]])
    assert inside(at_depths(np.vstack([px_in, border]))).all()
    # pixels at least 2 px outside the rect, in every direction
    px_out = np.vstack(
        [
            np.column_stack([rng.uniform(0, u0 - 2, 100), rng.uniform(0, 479, 100)]),
            np.column_stack([rng.uniform(u1 + 2, 639, 100), rng.uniform(0, 479, 100)]),
            np.column_stack([rng.uniform(0, 639, 100), rng.uniform(0, v0 - 2, 100)]),
            np.column_stack([rng.uniform(0, 639, 100), rng.uniform(v1 + 2, 479, 100)]),
        ]
    )
    assert not inside(at_depths(px_out)).any()
    # behind the camera (mirror of points inside) is outside
    X = at_depths(px_in)
    assert not inside(2 * cam.center - X).any()


def test_frustum_without_distortion_is_tight():
    cam = _camera(8)
    rect = (100.0, 80.0, 500.0, 400.0)
    planes = cam.frustum(rect)
    # points on the rect's border lie on the planes (to rounding), so the frustum is not widened
    u0, v0, u1, v1 = rect
    X = cam.center + cam.backproject(np.array([[u0, 200.0], [u1, 200.0], [300.0, v0], [300.0, v1]])) * 4.0
    vals = X @ planes[:4, :3].T + planes[:4, 3]
    np.testing.assert_allclose(np.diag(vals) / np.linalg.norm(planes[:4, :3], axis=1), 0.0, atol=1e-9)


# --- triangulation --------------------------------------------------------------------------------------
def _ring(n: int, dist=None) -> CameraGroup:
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n
        R, t = look_at(np.array([4 * np.cos(a), 4 * np.sin(a), 1.5 + 0.3 * (i % 2)]), np.array([0.0, 0.0, 1.0]))
        K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])
        cams.append(Camera(f"c{i}", K, dist, R, t, (640, 480)))
    return CameraGroup(cams)


@pytest.mark.parametrize("dist", [None, DIST5], ids=["none", "k5"])
def test_triangulate_recovers_points(dist):
    group = _ring(6, dist)
    X = np.random.default_rng(3).uniform([-0.5, -0.5, 0.2], [0.5, 0.5, 1.8], (50, 3))
    px = group.project(X)
    assert px.shape == (6, 50, 2)
    np.testing.assert_allclose(group.triangulate(px), X, atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(
    x=st.floats(-0.8, 0.8), y=st.floats(-0.8, 0.8), z=st.floats(0.0, 2.0), drop=st.sets(st.integers(0, 5), max_size=4)
)
def test_triangulate_ignores_nan_views(x, y, z, drop):
    group = _ring(6)
    X = np.array([[x, y, z]])
    px = group.project(X)
    px[sorted(drop), 0] = np.nan  # at least two views remain
    np.testing.assert_allclose(group.triangulate(px), X, atol=1e-6)


def test_triangulate_with_one_view_is_nan():
    group = _ring(4)
    px = group.project(np.array([[0.1, 0.2, 1.0]]))
    px[1:] = np.nan
    assert np.all(np.isnan(group.triangulate(px)))


# --- validation ------------------------------------------------------------------------------------------
GOOD_K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])


@pytest.mark.parametrize(
    "K",
    [
        np.eye(3)[:, :2],  # wrong shape
        np.hstack([GOOD_K, np.zeros((3, 1))]),
        np.diag([-500.0, 500.0, 1.0]),  # negative focal length
        np.diag([500.0, 0.0, 1.0]),
        np.diag([500.0, 500.0, 2.0]),  # not normalised
        np.diag([np.nan, 500.0, 1.0]),
        np.diag([500.0, np.inf, 1.0]),
    ],
)
def test_bad_intrinsics_raise(K):
    with pytest.raises(CalibrationError, match="K"):
        Camera("x", K, None, np.eye(3), np.zeros(3))


@pytest.mark.parametrize(
    "R",
    [
        2 * np.eye(3),  # scaled
        np.diag([1.0, 1.0, -1.0]),  # reflection (det -1)
        np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]]),  # sheared
        np.eye(2),  # wrong shape
        np.eye(4),
        np.full((3, 3), np.nan),
    ],
)
def test_non_rotation_raises(R):
    with pytest.raises(CalibrationError, match="R"):
        Camera("x", GOOD_K, None, R, np.zeros(3))


@pytest.mark.parametrize("t", [np.zeros(2), np.zeros(4), np.zeros((3, 3)), [0.0, np.nan, 1.0]])
def test_bad_translation_raises(t):
    with pytest.raises(CalibrationError, match="t"):
        Camera("x", GOOD_K, None, np.eye(3), t)


@pytest.mark.parametrize("dist", [[0.1], [0.1, 0.2, 0.3], np.zeros(6), np.zeros(14)])
def test_bad_distortion_length_raises(dist):
    with pytest.raises(CalibrationError, match="distortion"):
        Camera("x", GOOD_K, dist, np.eye(3), np.zeros(3))


@pytest.mark.parametrize("size", [(0, 480), (640, -1), (640,), "abc", (640, 480, 3)])
def test_bad_size_raises(size):
    with pytest.raises(CalibrationError, match="size"):
        Camera("x", GOOD_K, None, np.eye(3), np.zeros(3), size)


def test_nearly_orthonormal_rotation_is_accepted():
    R, _ = look_at(np.array([3.0, 1.0, 2.0]), np.zeros(3))
    Camera("x", GOOD_K, None, np.round(R, 6), np.zeros(3))  # 6 decimals, as calibration files store them


def test_distortion_is_zero_padded_to_eight():
    cam = Camera("x", GOOD_K, DIST5[:4], np.eye(3), np.zeros(3))
    np.testing.assert_array_equal(cam.dist, DIST5[:4] + [0, 0, 0, 0])
    assert cam.has_distortion
    assert not Camera("y", GOOD_K, None, np.eye(3), np.zeros(3)).has_distortion


# --- groups and dicts ------------------------------------------------------------------------------------
@pytest.mark.parametrize("dist", [None, DIST5, DIST8], ids=["none", "k5", "rational8"])
def test_to_dict_from_dict_is_lossless(dist):
    cam = _camera(11, dist, name="cam_07")
    d = json.loads(json.dumps(cam.to_dict()))  # through JSON too: floats survive exactly
    back = Camera.from_dict(d)
    assert back.name == cam.name and back.size == cam.size
    for attr in ("K", "dist", "R", "t"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(cam, attr))
    X = _points_in_view(cam, 10, np.random.default_rng(0))
    np.testing.assert_array_equal(back.project(X), cam.project(X))


def test_from_dict_missing_key_raises():
    d = _camera(1).to_dict()
    del d["R"]
    with pytest.raises(CalibrationError, match="R"):
        Camera.from_dict(d)


def test_group_dict_round_trip_and_lookup():
    group = _ring(3, DIST5)
    group.up = "-y"
    group.units = "mm"
    back = CameraGroup.from_dict(json.loads(json.dumps(group.to_dict())))
    assert back.names == ["c0", "c1", "c2"] and back.up == "-y" and back.units == "mm"
    np.testing.assert_array_equal(back["c1"].R, group[1].R)
    np.testing.assert_array_equal(back.up_vector, [0.0, -1.0, 0.0])
    with pytest.raises(KeyError):
        back["nope"]
    assert len(back) == 3 and [c.name for c in back] == back.names


def test_group_validation():
    cam = _camera(0, name="a")
    with pytest.raises(CalibrationError, match="at least one"):
        CameraGroup([])
    with pytest.raises(CalibrationError, match="unique"):
        CameraGroup([cam, _camera(1, name="a")])
    with pytest.raises(ValueError, match="up axis"):
        CameraGroup([cam], up="z")
    np.testing.assert_array_equal(up_vector("+x"), [1.0, 0.0, 0.0])
