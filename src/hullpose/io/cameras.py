"""Pinhole cameras with OpenCV lens distortion.

Conventions (as in OpenCV and EasyMocap): a world point ``X`` maps to camera coordinates
``x_cam = R @ X + t``; the pixel is ``K @ distort(x_cam / z)``. Pixel ``(0, 0)`` is the centre of the
top-left pixel. Units of ``t`` (and so of the world) are whatever the calibration uses.

Axis legend used in docstrings: C cameras, N points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Sequence

import cv2
import numpy as np

from hullpose.errors import CalibrationError

#: OpenCV's distortion vector layouts that we accept (k1 k2 p1 p2 [k3 [k4 k5 k6]]).
_DIST_LENGTHS = (0, 4, 5, 8)


def _as_dist(dist: np.ndarray | Sequence[float] | None) -> np.ndarray:
    """Distortion coefficients as an 8-vector (k1 k2 p1 p2 k3 k4 k5 k6), zero-padded."""
    d = np.zeros(8)
    if dist is None:
        return d
    arr = np.asarray(dist, dtype=float).ravel()
    if arr.size not in _DIST_LENGTHS:
        raise CalibrationError(
            f"distortion must have 0, 4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]]), got {arr.size}"
        )
    d[: arr.size] = arr
    return d


def check_rotation(R: np.ndarray, what: str = "R") -> np.ndarray:
    """Return ``R`` as a float 3×3 array, or raise if it is not a proper rotation (orthonormal, det +1)."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise CalibrationError(f"{what} must be a 3x3 rotation matrix, got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise CalibrationError(f"{what} is not a rotation matrix (it has non-finite entries)")
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > 1e-4 or np.linalg.det(R) < 0:
        raise CalibrationError(
            f"{what} is not a rotation matrix (|R R^T - I| = {err:.2g}, det = {np.linalg.det(R):.3f})"
        )
    return R


@dataclass(eq=False)
class Camera:
    """One calibrated camera.

    Parameters
    ----------
    name : str
        The camera's name as the capture folders use it (``mask/<name>/``).
    K : (3, 3) ndarray
        Intrinsic matrix, pixels.
    dist : (8,) ndarray
        OpenCV distortion coefficients k1 k2 p1 p2 k3 k4 k5 k6 (shorter vectors are zero-padded).
    R : (3, 3) ndarray
        World-to-camera rotation.
    t : (3,) ndarray
        World-to-camera translation, in world units.
    size : (int, int) or None
        Image width and height, pixels; ``None`` until known (some calibration formats do not store
        it, the capture loader fills it in from the first image).
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=float)
        if self.K.shape != (3, 3):
            raise CalibrationError(f"camera {self.name}: K must be 3x3, got shape {self.K.shape}")
        if not np.all(np.isfinite(self.K)) or not (self.K[0, 0] > 0 and self.K[1, 1] > 0) or abs(self.K[2, 2] - 1) > 1e-9:
            raise CalibrationError(f"camera {self.name}: K is not an intrinsic matrix (fx, fy > 0, K[2,2] = 1)")
        self.dist = _as_dist(self.dist)
        self.R = check_rotation(self.R, f"camera {self.name}: R")
        self.t = np.asarray(self.t, dtype=float).ravel()
        if self.t.shape != (3,):
            raise CalibrationError(f"camera {self.name}: t must have 3 values, got {self.t.size}")
        if not np.all(np.isfinite(self.t)) or not np.all(np.isfinite(self.dist)):
            raise CalibrationError(f"camera {self.name}: t and the distortion must be finite")
        if self.size is not None:
            try:
                w, h = (int(round(float(v))) for v in self.size)
            except (TypeError, ValueError, OverflowError):  # not two numbers, or NaN / infinite
                raise CalibrationError(f"camera {self.name}: image size must be (width, height), got {self.size!r}") from None
            if w <= 0 or h <= 0:
                raise CalibrationError(f"camera {self.name}: image size must be positive, got {self.size}")
            self.size = (w, h)

    # --- geometry -------------------------------------------------------------------------------------
    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates, ``-R^T t``."""
        return -self.R.T @ self.t

    @property
    def P(self) -> np.ndarray:
        """The 3×4 projection matrix ``K [R | t]`` (ignores distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist != 0))

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) to camera coordinates (N, 3)."""
        return np.asarray(points, dtype=float) @ self.R.T + self.t

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project world points (N, 3) to pixels (N, 2) with lens distortion (OpenCV's model).

        Points behind the camera (z <= 0) give NaN, and so does the camera's centre itself, whose depth
        comes out of ``R X + t`` as rounding error of either sign.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        xc = self.to_camera(pts)
        z = xc[:, 2]
        rounding = 1e-12 * (1.0 + np.abs(pts).max(axis=1, initial=0.0) + np.abs(self.t).max())
        with np.errstate(divide="ignore", invalid="ignore"):
            x = xc[:, 0] / z
            y = xc[:, 1] / z
        xd, yd = distort_normalized(x, y, self.dist)
        u = self.K[0, 0] * xd + self.K[0, 1] * yd + self.K[0, 2]
        v = self.K[1, 1] * yd + self.K[1, 2]
        uv = np.stack([u, v], axis=1)
        uv[z <= rounding] = np.nan
        return uv

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Distorted pixels (N, 2) to normalised undistorted image coordinates (N, 2)."""
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        if not self.has_distortion:
            ones = np.ones((px.shape[0], 1))
            homog = np.hstack([px[:, 0, :], ones]) @ np.linalg.inv(self.K).T
            return homog[:, :2]
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4.x names the iterating variant separately
            out = cv2.undistortPointsIter(px, self.K, self.dist, None, None, crit)
        else:
            out = cv2.undistortPoints(px, self.K, self.dist, None, None, None, crit)
        return out[:, 0, :]

    def backproject(self, pixels: np.ndarray) -> np.ndarray:
        """Unit ray directions (N, 3) in world coordinates through the given (distorted) pixels (N, 2).

        The rays start at :attr:`center`.
        """
        xy = self.undistort_pixels(pixels)
        d_cam = np.hstack([xy, np.ones((xy.shape[0], 1))])
        d = d_cam @ self.R  # R^T d for each row
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def frustum(self, rect: tuple[float, float, float, float]) -> np.ndarray:
        """Half-spaces bounding the viewing frustum of a pixel rectangle.

        Parameters
        ----------
        rect : (u0, v0, u1, v1)
            Pixel rectangle (inclusive corners, distorted pixel coordinates).

        Returns
        -------
        (5, 4) ndarray
            Rows ``(a, b, c, d)``; a world point ``X`` is inside when ``a x + b y + c z + d <= 0`` for every
            row (scipy's ``HalfspaceIntersection`` convention). Four planes pass through the camera centre;
            the fifth keeps points in front of the camera. With lens distortion the straight frustum
            through the four undistorted corners is used, widened to contain the undistorted edges.
        """
        u0, v0, u1, v1 = rect
        # Sample the rectangle's border: with distortion its edges are curved once undistorted.
        n = 16
        us = np.linspace(u0, u1, n)
        vs = np.linspace(v0, v1, n)
        edges = {
            "top": np.stack([us, np.full(n, v0)], 1),
            "right": np.stack([np.full(n, u1), vs], 1),
            "bottom": np.stack([us[::-1], np.full(n, v1)], 1),
            "left": np.stack([np.full(n, u0), vs[::-1]], 1),
        }
        norm = {k: self.undistort_pixels(e) for k, e in edges.items()}
        # In normalised camera coordinates each side is bounded by a line; take the most outward sample.
        x_lo = norm["left"][:, 0].min()
        x_hi = norm["right"][:, 0].max()
        y_lo = norm["top"][:, 1].min()
        y_hi = norm["bottom"][:, 1].max()
        # Camera-frame planes through the origin, normal pointing outwards: inside <=> n . x_cam <= 0.
        normals_cam = np.array(
            [
                [-1.0, 0.0, x_lo],  # x/z >= x_lo
                [1.0, 0.0, -x_hi],  # x/z <= x_hi
                [0.0, -1.0, y_lo],  # y/z >= y_lo
                [0.0, 1.0, -y_hi],  # y/z <= y_hi
                [0.0, 0.0, -1.0],  # z >= 0 (in front)
            ]
        )
        # n . (R X + t) <= 0  <=>  (R^T n) . X + n . t <= 0
        a = normals_cam @ self.R
        d = normals_cam @ self.t
        return np.hstack([a, d[:, None]])

    # --- serialisation ------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """A lossless plain-dict form (lists of floats), the inverse of :meth:`from_dict`."""
        return {
            "name": self.name,
            "size": list(self.size) if self.size else None,
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        try:
            return cls(d["name"], np.array(d["K"]), np.array(d["dist"]), np.array(d["R"]), np.array(d["t"]), d.get("size"))
        except KeyError as exc:
            raise CalibrationError(f"camera dict is missing key {exc}") from None


def distort_normalized(x: np.ndarray, y: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply OpenCV's radial-tangential (rational) distortion to normalised coordinates."""
    k1, k2, p1, p2, k3, k4, k5, k6 = _as_dist(dist)
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


@dataclass(eq=False)
class CameraGroup:
    """The synchronized cameras of a rig, in a fixed order.

    ``up`` names the world's up axis (``"+z"`` by default, also ``"-z"``, ``"+y"``, ``"-y"``, ``"+x"``, ``"-x"``).
    """

    cameras: list[Camera]
    up: str = "+z"
    units: str = "m"

    def __post_init__(self) -> None:
        if not self.cameras:
            raise CalibrationError("a calibration must contain at least one camera")
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            raise CalibrationError(f"camera names must be unique, got {names}")
        up_vector(self.up)  # validates

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    def __getitem__(self, key: int | str) -> Camera:
        if isinstance(key, str):
            for cam in self.cameras:
                if cam.name == key:
                    return cam
            raise KeyError(key)
        return self.cameras[key]

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    @property
    def up_vector(self) -> np.ndarray:
        return up_vector(self.up)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project world points (N, 3) into every camera: (C, N, 2) pixels."""
        return np.stack([c.project(points) for c in self.cameras])

    def triangulate(self, pixels: np.ndarray) -> np.ndarray:
        """Linear (DLT) triangulation of (C, N, 2) pixels to (N, 3) world points; NaN pixels are ignored."""
        pixels = np.asarray(pixels, dtype=float)
        n = pixels.shape[1]
        out = np.full((n, 3), np.nan)
        norm = [c.undistort_pixels(np.nan_to_num(pixels[i])) for i, c in enumerate(self.cameras)]
        for j in range(n):
            rows = []
            for i, cam in enumerate(self.cameras):
                if np.any(np.isnan(pixels[i, j])):
                    continue
                P = np.hstack([cam.R, cam.t[:, None]])
                x, y = norm[i][j]
                rows += [x * P[2] - P[0], y * P[2] - P[1]]
            if len(rows) >= 4:
                _, _, vt = np.linalg.svd(np.array(rows))
                out[j] = vt[-1, :3] / vt[-1, 3]
        return out

    def to_dict(self) -> dict:
        return {"up": self.up, "units": self.units, "cameras": [c.to_dict() for c in self.cameras]}

    @classmethod
    def from_dict(cls, d: dict) -> "CameraGroup":
        return cls([Camera.from_dict(c) for c in d["cameras"]], up=d.get("up", "+z"), units=d.get("units", "m"))


def up_vector(up: str) -> np.ndarray:
    """The unit vector of an up-axis name such as ``"+z"``."""
    axes = {"x": 0, "y": 1, "z": 2}
    if len(up) != 2 or up[0] not in "+-" or up[1] not in axes:
        raise ValueError(f"up axis must be one of +x, -x, +y, -y, +z, -z, got {up!r}")
    v = np.zeros(3)
    v[axes[up[1]]] = 1.0 if up[0] == "+" else -1.0
    return v


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera ``(R, t)`` of a camera at ``eye`` looking at ``target`` (image y axis points down)."""
    eye = np.asarray(eye, dtype=float)
    fwd = np.asarray(target, dtype=float) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight along up: pick any right vector
        right = np.cross(fwd, np.array([1.0, 0.0, 0.0]))
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd])
    return R, -R @ eye

