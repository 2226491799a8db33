"""Exact ray casting of the body: a mask pixel is on iff the ray through its centre hits a primitive.

Rays start at the camera centre and pass through the pixel centres, lens distortion included (their
normalised coordinates are undistorted once per camera). Each primitive is tested only over the pixels of
its bounding box's image; the nearest hit gives the pixel's depth, primitive and (for shading) normal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hullpose.io.cameras import Camera, distort_normalized
from hullpose.synthetic.body import _MATERIAL_NAMES, Capsule, Primitive
from hullpose.synthetic.cameras import _undistort_normalized

_RAY_CACHE: dict[tuple, np.ndarray] = {}


# --- kernels ----------------------------------------------------------------------------------------------------
@njit(cache=True)
def _hit_capsule(dx, dy, dz, q):
    """Distance along the unit ray from the origin to the capsule ``q`` (a, b, r), or -1."""
    ax, ay, az, bx, by, bz, r = q[0], q[1], q[2], q[3], q[4], q[5], q[6]
    best = np.inf
    # lateral surface of the cylinder a-b
    bax, bay, baz = bx - ax, by - ay, bz - az
    baba = bax * bax + bay * bay + baz * baz
    bard = bax * dx + bay * dy + baz * dz
    baoa = -(bax * ax + bay * ay + baz * az)
    rdoa = -(dx * ax + dy * ay + dz * az)
    oaoa = ax * ax + ay * ay + az * az
    A = baba - bard * bard
    if A > 1e-14:
        B = baba * rdoa - baoa * bard
        C = baba * oaoa - baoa * baoa - r * r * baba
        h = B * B - A * C
        if h >= 0.0:
            t = (-B - math.sqrt(h)) / A
            y = baoa + t * bard
            if t > 0.0 and y > 0.0 and y < baba:
                best = t
    # the two end spheres
    for k in range(2):
        cx, cy, cz = q[3 * k], q[3 * k + 1], q[3 * k + 2]
        b = -(dx * cx + dy * cy + dz * cz)
        c = cx * cx + cy * cy + cz * cz - r * r
        h = b * b - c
        if h >= 0.0:
            t = -b - math.sqrt(h)
            if t > 0.0 and t < best:
                best = t
    return best if best < np.inf else -1.0


@njit(cache=True)
def _hit_ellipsoid(dx, dy, dz, q):
    """Distance along the unit ray from the origin to the ellipsoid ``q`` (centre, 3x3 M to the unit sphere), or -1."""
    cx, cy, cz = q[0], q[1], q[2]
    ox = -(q[3] * cx + q[4] * cy + q[5] * cz)
    oy = -(q[6] * cx + q[7] * cy + q[8] * cz)
    oz = -(q[9] * cx + q[10] * cy + q[11] * cz)
    ex = q[3] * dx + q[4] * dy + q[5] * dz
    ey = q[6] * dx + q[7] * dy + q[8] * dz
    ez = q[9] * dx + q[10] * dy + q[11] * dz
    A = ex * ex + ey * ey + ez * ez
    B = ox * ex + oy * ey + oz * ez
    C = ox * ox + oy * oy + oz * oz - 1.0
    h = B * B - A * C
    if h < 0.0:
        return -1.0
    t = (-B - math.sqrt(h)) / A
    return t if t > 0.0 else -1.0


@njit(cache=True)
def _pixel_ray(rays, use_rays, kinv, u, v):
    """Normalised image coordinates of the ray through pixel (u, v): ``rays[v, u]`` (distorted) or ``kinv`` (pinhole)."""
    if use_rays:
        xn = rays[v, u, 0]
        yn = rays[v, u, 1]
    else:
        xn = kinv[0] * u + kinv[1] * v + kinv[2]
        yn = kinv[3] * v + kinv[4]
    return xn, yn


@njit(cache=True)
def _nearest_hits(kind, params, rects, rays, use_rays, kinv, x0, y0, depth, prim):
    """Nearest hit per pixel of a crop (origin x0, y0) over the primitives' pixel rectangles.

    Rays start at the camera centre (the origin of camera coordinates) through the pixel centres; their
    normalised image coordinates come from ``rays[v, u]`` (distorted cameras) or ``kinv`` (pinhole).
    """
    for p in range(kind.shape[0]):
        q = params[p]
        for v in range(rects[p, 1], rects[p, 3] + 1):
            for u in range(rects[p, 0], rects[p, 2] + 1):
                xn, yn = _pixel_ray(rays, use_rays, kinv, u, v)
                inv = 1.0 / math.sqrt(xn * xn + yn * yn + 1.0)
                dx, dy, dz = xn * inv, yn * inv, inv
                if kind[p] == 0:
                    t = _hit_capsule(dx, dy, dz, q)
                else:
                    t = _hit_ellipsoid(dx, dy, dz, q)
                if t > 0.0 and t < depth[v - y0, u - x0]:
                    depth[v - y0, u - x0] = t
                    prim[v - y0, u - x0] = p


@njit(cache=True)
def _capsule_normal(px, py, pz, q):
    """Outward (unnormalised) normal of the capsule ``q`` at the surface point p."""
    bax, bay, baz = q[3] - q[0], q[4] - q[1], q[5] - q[2]
    L2 = bax * bax + bay * bay + baz * baz
    s = ((px - q[0]) * bax + (py - q[1]) * bay + (pz - q[2]) * baz) / L2 if L2 > 0 else 0.0
    s = min(max(s, 0.0), 1.0)
    return px - q[0] - s * bax, py - q[1] - s * bay, pz - q[2] - s * baz


@njit(cache=True)
def _ellipsoid_normal(px, py, pz, q):
    """Outward (unnormalised) normal of the ellipsoid ``q`` at the surface point p: M^T M (p - c)."""
    lx, ly, lz = px - q[0], py - q[1], pz - q[2]
    ux = q[3] * lx + q[4] * ly + q[5] * lz
    uy = q[6] * lx + q[7] * ly + q[8] * lz
    uz = q[9] * lx + q[10] * ly + q[11] * lz
    nx = q[3] * ux + q[6] * uy + q[9] * uz
    ny = q[4] * ux + q[7] * uy + q[10] * uz
    nz = q[5] * ux + q[8] * uy + q[11] * uz
    return nx, ny, nz


@njit(cache=True)
def _hit_normals(kind, params, rays, use_rays, kinv, x0, y0, depth, prim, normals):
    """Unit surface normals (camera coordinates) at the hits :func:`_nearest_hits` found."""
    hh, ww = depth.shape
    for i in range(hh):
        for j in range(ww):
            p = prim[i, j]
            if p < 0:
                continue
            xn, yn = _pixel_ray(rays, use_rays, kinv, j + x0, i + y0)
            inv = depth[i, j] / math.sqrt(xn * xn + yn * yn + 1.0)
            px, py, pz = xn * inv, yn * inv, inv
            if kind[p] == 0:
                nx, ny, nz = _capsule_normal(px, py, pz, params[p])
            else:
                nx, ny, nz = _ellipsoid_normal(px, py, pz, params[p])
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if nn > 0:
                normals[i, j, 0] = nx / nn
                normals[i, j, 1] = ny / nn
                normals[i, j, 2] = nz / nn


# --- the body and the cameras, packed for the kernels -----------------------------------------------------------
class _Body:
    """The primitives of one pose packed for the ray caster."""

    def __init__(self, prims: list[Primitive]):
        P = len(prims)
        self.prims = prims
        self.kind = np.array([0 if isinstance(p, Capsule) else 1 for p in prims], dtype=np.int64)
        self.params = np.zeros((P, 12))
        self.lo = np.empty((P, 3))
        self.hi = np.empty((P, 3))
        self.material = np.array([_MATERIAL_NAMES.index(p.material) for p in prims])
        for i, p in enumerate(prims):
            if isinstance(p, Capsule):
                self.params[i, 0:3], self.params[i, 3:6], self.params[i, 6] = p.a, p.b, p.radius
            else:
                self.params[i, 0:3] = p.center
                self.params[i, 3:12] = (p.axes.T / p.radii[:, None]).ravel()  # x -> S^-1 A^T (x - c)
            self.lo[i], self.hi[i] = p.aabb()

    def in_camera(self, cam: Camera) -> np.ndarray:
        """The primitives' parameters (P, 12) in the camera's coordinates."""
        params = self.params.copy()
        R, t = cam.R, cam.t
        cap = self.kind == 0
        params[cap, 0:3] = self.params[cap, 0:3] @ R.T + t
        params[cap, 3:6] = self.params[cap, 3:6] @ R.T + t
        ell = ~cap
        params[ell, 0:3] = self.params[ell, 0:3] @ R.T + t
        M = self.params[ell, 3:12].reshape(-1, 3, 3) @ R.T  # world->unit sphere, composed with camera->world
        params[ell, 3:12] = M.reshape(-1, 9)
        return params


def _distorted_rays(cam: Camera) -> np.ndarray:
    """(H, W, 2) float32 undistorted normalised coordinates of the pixel centres, read-only and cached."""
    w, h = cam.size
    key = (cam.K.tobytes(), cam.dist.tobytes(), w, h)
    if key not in _RAY_CACHE:
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        Ki = np.linalg.inv(cam.K)
        xd = Ki[0, 0] * u + Ki[0, 1] * v + Ki[0, 2]
        yd = Ki[1, 1] * v + Ki[1, 2]
        xn, yn = _undistort_normalized(xd, yd, cam.dist)
        rays = np.stack([xn, yn], axis=2).astype(np.float32)
        rays.flags.writeable = False
        if len(_RAY_CACHE) >= 16:  # a small cache: distorted rays cost a Newton solve per pixel
            _RAY_CACHE.pop(next(iter(_RAY_CACHE)))
        _RAY_CACHE[key] = rays
    return _RAY_CACHE[key]


def _box_outlines(pc: np.ndarray, n: int = 24) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Outlines of the normalised rectangles bounding boxes' corners (P, 8, 3) in camera coordinates.

    Returns x (P, 4n), y (P, 4n) of ``n`` samples per edge (the distorted outline bounds the pixels to
    test) and whether each box reaches behind the camera (its outline is then meaningless).
    """
    z = pc[..., 2]
    behind = z.min(axis=1) <= 1e-6
    zs = np.where(z > 1e-6, z, 1.0)
    xn, yn = pc[..., 0] / zs, pc[..., 1] / zs
    x_lo, x_hi, y_lo, y_hi = xn.min(1), xn.max(1), yn.min(1), yn.max(1)
    s = np.linspace(0.0, 1.0, n)
    ex = np.concatenate([np.outer(x_lo, 1 - s) + np.outer(x_hi, s), np.outer(x_lo, 1 - s) + np.outer(x_hi, s),
                         np.repeat(x_lo[:, None], n, 1), np.repeat(x_hi[:, None], n, 1)], axis=1)  # fmt: skip
    ey = np.concatenate([np.repeat(y_lo[:, None], n, 1), np.repeat(y_hi[:, None], n, 1),
                         np.outer(y_lo, 1 - s) + np.outer(y_hi, s), np.outer(y_lo, 1 - s) + np.outer(y_hi, s)], axis=1)  # fmt: skip
    return ex, ey, behind


class _View:
    """Per-camera data the renderer reuses across frames: pixel rays and the clean plates."""

    def __init__(self, cam: Camera):
        if cam.size is None:
            raise ValueError(f"camera {cam.name}: image size unknown")
        self.cam = cam
        self.w, self.h = cam.size
        Ki = np.linalg.inv(cam.K)
        self.kinv = np.array([Ki[0, 0], Ki[0, 1], Ki[0, 2], Ki[1, 1], Ki[1, 2]])
        self._rays: np.ndarray | None = None
        self.plates: dict[int, np.ndarray] = {}

    @property
    def rays(self) -> np.ndarray:
        """(H, W, 2) float32 normalised undistorted coordinates of the pixel centres (computed once)."""
        if self._rays is None and self.cam.has_distortion:
            self._rays = _distorted_rays(self.cam)
        elif self._rays is None:
            u, v = np.meshgrid(np.arange(self.w, dtype=np.float32), np.arange(self.h, dtype=np.float32))
            k = self.kinv.astype(np.float32)
            self._rays = np.stack([k[0] * u + k[1] * v + k[2], k[3] * v + k[4]], axis=2)
        return self._rays

    def pixel_rects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Pixel rectangles (P, 4) u0 v0 u1 v1 (inclusive, clipped; empty when u1 < u0) bounding boxes (P, 3)."""
        cam = self.cam
        sel = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=bool)  # (8, 3)
        corners = np.where(sel[None], hi[:, None, :], lo[:, None, :])  # (P, 8, 3)
        ex, ey, behind = _box_outlines(corners @ cam.R.T + cam.t)
        if cam.has_distortion:
            ex, ey = distort_normalized(ex, ey, cam.dist)
        K = cam.K
        u = K[0, 0] * ex + K[0, 1] * ey + K[0, 2]
        v = K[1, 1] * ey + K[1, 2]
        pad = 2.0 if cam.has_distortion else 1.0
        rects = np.empty((lo.shape[0], 4), dtype=np.int64)
        rects[:, 0] = np.floor(u.min(1) - pad)
        rects[:, 1] = np.floor(v.min(1) - pad)
        rects[:, 2] = np.ceil(u.max(1) + pad)
        rects[:, 3] = np.ceil(v.max(1) + pad)
        rects[behind] = np.array([0, 0, self.w - 1, self.h - 1])
        rects[:, 0:2] = np.maximum(rects[:, 0:2], 0)
        rects[:, 2] = np.minimum(rects[:, 2], self.w - 1)
        rects[:, 3] = np.minimum(rects[:, 3], self.h - 1)
        return rects

    def cast(self, body: _Body, want_normals: bool):
        """Ray-cast the body: (crop origin (x0, y0), depth (h, w), primitive index (h, w), camera normals or None)."""
        cam = self.cam
        rects = self.pixel_rects(body.lo, body.hi)
        ok = (rects[:, 2] >= rects[:, 0]) & (rects[:, 3] >= rects[:, 1])
        if not ok.any():
            return (0, 0), np.full((0, 0), np.inf, np.float32), np.full((0, 0), -1, np.int16), None
        x0, y0 = int(rects[ok, 0].min()), int(rects[ok, 1].min())
        x1, y1 = int(rects[ok, 2].max()), int(rects[ok, 3].max())
        idx = np.flatnonzero(ok)
        kind, params = body.kind[idx], np.ascontiguousarray(body.in_camera(cam)[idx])
        shape = (y1 - y0 + 1, x1 - x0 + 1)
        depth = np.full(shape, np.inf, np.float32)
        prim = np.full(shape, -1, np.int16)
        use_rays = cam.has_distortion
        rays = self.rays if use_rays else np.zeros((1, 1, 2), np.float32)
        _nearest_hits(kind, params, np.ascontiguousarray(rects[idx]), rays, use_rays, self.kinv, x0, y0, depth, prim)
        normals = None
        if want_normals:
            normals = np.zeros((*shape, 3), np.float32)
            _hit_normals(kind, params, rays, use_rays, self.kinv, x0, y0, depth, prim, normals)
        prim = np.where(prim >= 0, idx[np.maximum(prim, 0)], -1).astype(np.int16)
        return (x0, y0), depth, prim, normals

    def mask(self, body: _Body) -> np.ndarray:
        (x0, y0), depth, prim, _ = self.cast(body, False)
        m = np.zeros((self.h, self.w), bool)
        m[y0 : y0 + prim.shape[0], x0 : x0 + prim.shape[1]] = prim >= 0
        return m
