"""Shared fixtures and geometric helpers of the foundation / visual-hull tests.

Everything is small (a few frames, a few cameras, small images) so the whole set stays fast on two cores.
Helpers are exposed as fixtures; the session capture's constants are imported from here by ``test_capture``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.io.cameras import Camera, CameraGroup, look_at

#: The session capture: 4 ring cameras, 3 frames of the walk, 160x120 RGB + masks + clean plates.
CAPTURE_CAMERAS = 4
CAPTURE_FRAMES = 3
CAPTURE_SIZE = (160, 120)


def _sphere_masks(cameras, centre, radius: float) -> list[np.ndarray]:
    """Exact silhouettes of a ball: a pixel is on iff the ray through its centre (lens distortion
    undone by :meth:`Camera.backproject`) passes within ``radius`` of ``centre`` in front of the camera."""
    centre = np.asarray(centre, dtype=float)
    out = []
    for cam in cameras:
        w, h = cam.size
        uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        d = cam.backproject(np.stack([uu.ravel(), vv.ravel()], 1))
        v = centre - cam.center
        along = d @ v
        dist2 = v @ v - along**2
        out.append(((dist2 <= radius * radius) & (along > 0)).reshape(h, w))
    return out


def _box_masks(cameras, lo, hi) -> list[np.ndarray]:
    """Exact silhouettes of an axis-aligned box ``[lo, hi]`` by the slab test on each pixel-centre ray."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    out = []
    for cam in cameras:
        w, h = cam.size
        uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        d = cam.backproject(np.stack([uu.ravel(), vv.ravel()], 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = (lo - cam.center) / d
            t1 = (hi - cam.center) / d
        near = np.nanmax(np.minimum(t0, t1), axis=1)
        far = np.nanmin(np.maximum(t0, t1), axis=1)
        out.append(((near <= far) & (far > 0)).reshape(h, w))
    return out


def _sphere_hull_fraction(cameras, centre, radius: float, points: np.ndarray) -> np.ndarray:
    """Membership of points in the exact (continuous) visual hull of a ball: the intersection of the
    cameras' tangent cones (apex at the camera centre, half-angle asin(radius / distance))."""
    centre = np.asarray(centre, dtype=float)
    inside = np.ones(len(points), bool)
    for cam in cameras:
        axis = centre - cam.center
        dist = np.linalg.norm(axis)
        v = points - cam.center
        cos = (v @ axis) / (np.linalg.norm(v, axis=1) * dist)
        inside &= cos >= np.cos(np.arcsin(radius / dist))
    return inside


def _orbit_cameras(
    elevations_deg,
    n_per_ring,
    *,
    distance: float = 3.0,
    target=(0.0, 0.0, 1.0),
    size=(320, 240),
    focal: float = 600.0,
    dist=None,
    phase_deg: float = 0.0,
) -> list[Camera]:
    """Cameras on rings of the given elevations around ``target``, all looking at it."""
    target = np.asarray(target, dtype=float)
    cams = []
    w, h = size
    K = np.array([[focal, 0.0, (w - 1) / 2], [0.0, focal, (h - 1) / 2], [0.0, 0.0, 1.0]])
    for ring, (el, n) in enumerate(zip(elevations_deg, n_per_ring)):
        e = np.radians(el)
        for i in range(n):
            a = np.radians(phase_deg + 360.0 * i / n + 22.5 * ring)
            eye = target + distance * np.array([np.cos(a) * np.cos(e), np.sin(a) * np.cos(e), np.sin(e)])
            R, t = look_at(eye, target)
            cams.append(Camera(f"c{len(cams):02d}", K, dist, R, t, size))
    return cams


@pytest.fixture(scope="session")
def sphere_masks():
    return _sphere_masks


@pytest.fixture(scope="session")
def box_masks():
    return _box_masks


@pytest.fixture(scope="session")
def sphere_hull_fraction():
    return _sphere_hull_fraction


@pytest.fixture(scope="session")
def orbit_cameras():
    return _orbit_cameras


@pytest.fixture(scope="session")
def capture_cameras() -> list[Camera]:
    """The cameras of the session capture (known to the tests, written by the generator)."""
    return syn.ring_cameras(CAPTURE_CAMERAS, size=CAPTURE_SIZE)


@pytest.fixture(scope="session")
def synthetic_capture(tmp_path_factory, capture_cameras) -> Path:
    """A small synthetic capture written once per session; read-only (copy it to modify it)."""
    out = tmp_path_factory.mktemp("capture") / "walk"
    syn.write_capture(out, motion="walk", frames=CAPTURE_FRAMES, cameras=capture_cameras, rgb=True, seed=1, noise=2.0)
    return out


@pytest.fixture
def capture_copy(synthetic_capture, tmp_path) -> Path:
    """A private copy of the session capture that a test may damage."""
    dst = tmp_path / "capture"
    shutil.copytree(synthetic_capture, dst)
    return dst


@pytest.fixture(scope="session")
def body_scene():
    """8 ring cameras (320x240), a walking pose, its exact masks and ground-truth keypoints."""
    cams = syn.ring_cameras(8, size=(320, 240))
    pose = syn.motion_pose("walk", 7, 30.0)
    masks = syn.render_masks(cams, pose)
    return CameraGroup(cams), pose, masks, syn.pose_keypoints(pose)
