"""The textured room behind the person, deterministic from a seed.

A 14 m x 14 m x 4 m box around the origin: a checkerboard floor, value-noise textured walls with a
skirting board and striped posters, a ceiling, and a soft falloff of the light away from the centre.
Each pixel shows the surface its ray leaves the room through.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hullpose.synthetic.raycast import _View

_ROOM_HALF = 7.0  # m, walls at x, y = +-7
_ROOM_HEIGHT = 4.0  # m


@njit(cache=True)
def _room_hits(rays, R, c, L, Hr):
    """Where each pixel's ray leaves the room box |x|, |y| <= L, 0 <= z <= Hr.

    Returns the surface id (0 floor, 1 wall x=-L, 2 x=+L, 3 y=-L, 4 y=+L, 5 ceiling, 6 none) and the hit
    point (world metres) per pixel.
    """
    h, w = rays.shape[0], rays.shape[1]
    surf = np.full((h, w), 6, np.int8)
    hit = np.zeros((h, w, 3), np.float32)
    axes = (2, 0, 0, 1, 1, 2)
    values = (0.0, -L, L, -L, L, Hr)
    for i in range(h):
        for j in range(w):
            xn, yn = rays[i, j, 0], rays[i, j, 1]
            d0 = R[0, 0] * xn + R[1, 0] * yn + R[2, 0]
            d1 = R[0, 1] * xn + R[1, 1] * yn + R[2, 1]
            d2 = R[0, 2] * xn + R[1, 2] * yn + R[2, 2]
            best = np.inf
            for k in range(6):
                a = axes[k]
                da = d0 if a == 0 else (d1 if a == 1 else d2)
                if da == 0.0:
                    continue
                t = (values[k] - c[a]) / da
                if t <= 0.0 or t >= best:
                    continue
                px, py, pz = c[0] + t * d0, c[1] + t * d1, c[2] + t * d2
                if abs(px) <= L + 1e-6 and abs(py) <= L + 1e-6 and pz >= -1e-6 and pz <= Hr + 1e-6:
                    best = t
                    surf[i, j] = k
                    hit[i, j, 0], hit[i, j, 1], hit[i, j, 2] = px, py, pz
    return surf, hit


@njit(cache=True)
def _value_noise(lat, s, t):
    """Two-octave value noise in [0, 1] at surface coordinates (metres); ``lat`` is (2, 64, 64)."""
    out = 0.0
    for octave in range(2):
        cell = 0.45 if octave == 0 else 0.07
        weight = 0.65 if octave == 0 else 0.35
        gs, gt = s / cell, t / cell
        fi, fj = math.floor(gs), math.floor(gt)
        fs, ft = gs - fi, gt - fj
        fs, ft = fs * fs * (3 - 2 * fs), ft * ft * (3 - 2 * ft)
        i0, j0 = int(fi) % 64, int(fj) % 64
        i1, j1 = (i0 + 1) % 64, (j0 + 1) % 64
        v = (lat[octave, i0, j0] * (1 - fs) + lat[octave, i1, j0] * fs) * (1 - ft)
        v += (lat[octave, i0, j1] * (1 - fs) + lat[octave, i1, j1] * fs) * ft
        out += weight * v
    return out


@njit(cache=True)
def _wall_colour(k, x, y, z, lattices, wall_rgb, posters, col):
    """Colour of wall ``k`` (1-4) at a point into ``col``: textured panels, a skirting board and striped posters."""
    s = y if k <= 2 else x
    f = 0.68 + 0.5 * _value_noise(lattices[k], s, z) - 0.07 * (int(math.floor(s / 0.9)) & 1)
    if z < 0.12:
        f *= 0.55
    for ch in range(3):
        col[ch] = wall_rgb[k - 1, ch] * f
    for q in range(posters.shape[1]):
        s0, s1, z0, z1 = posters[k - 1, q, 0], posters[k - 1, q, 1], posters[k - 1, q, 2], posters[k - 1, q, 3]
        if s0 <= s <= s1 and z0 <= z <= z1:
            stripes = 0.75 + 0.25 * math.sin((s - s0) * 23.0 + (z - z0) * 11.0)
            for ch in range(3):
                col[ch] = posters[k - 1, q, 4 + ch] * stripes


@njit(cache=True)
def _shade_room(surf, hit, lattices, wall_rgb, floor_rgb, posters, L, out):
    """Colour each pixel by the room surface its ray leaves through (see :func:`_room_hits`)."""
    h, w = surf.shape
    col = np.empty(3)
    for i in range(h):
        for j in range(w):
            k = surf[i, j]
            x, y, z = hit[i, j, 0], hit[i, j, 1], hit[i, j, 2]
            if k == 6:  # no surface (a camera outside the room looking away)
                col[0], col[1], col[2] = 150.0, 170.0, 200.0
            elif k == 0:  # floor: 0.5 m checkerboard
                c = (int(math.floor(x / 0.5)) + int(math.floor(y / 0.5))) & 1
                f = 0.8 + 0.4 * _value_noise(lattices[0], x, y)
                for ch in range(3):
                    col[ch] = floor_rgb[c, ch] * f
            elif k == 5:  # ceiling
                f = 0.9 + 0.1 * _value_noise(lattices[5], x, y)
                col[0], col[1], col[2] = 215.0 * f, 215.0 * f, 210.0 * f
            else:
                _wall_colour(k, x, y, z, lattices, wall_rgb, posters, col)
            # a soft falloff of the light with distance from the room centre
            fall = 1.05 - 0.25 * min(math.sqrt(x * x + y * y) / (L * 1.4), 1.0)
            for ch in range(3):
                v = col[ch] * fall + 0.5
                out[i, j, ch] = 0 if v < 0 else (255 if v >= 255 else int(v))


class _Room:
    """The deterministic textured room of a seed: value-noise lattices, wall colours and posters."""

    def __init__(self, seed: int):
        rng = np.random.default_rng([int(seed), 0x51A7E])
        self.lattices = rng.random((6, 2, 64, 64)).astype(np.float32)  # per surface, two octaves
        palette = np.array([[196, 186, 168], [170, 182, 190], [186, 170, 160], [176, 188, 170], [200, 196, 186]], float)
        self.wall_rgb = palette[rng.permutation(len(palette))[:4]] * rng.uniform(0.85, 1.05, (4, 1))
        self.posters = []  # per wall: (s0, s1, z0, z1, rgb)
        for _ in range(4):
            items = []
            for _ in range(4):
                w, h = rng.uniform(0.5, 1.6), rng.uniform(0.4, 1.2)
                s0, z0 = rng.uniform(-_ROOM_HALF + 0.3, _ROOM_HALF - 0.3 - w), rng.uniform(0.25, 2.7 - h)
                items.append((s0, s0 + w, z0, z0 + h, rng.uniform(30, 230, 3)))
            self.posters.append(items)
        self.floor_rgb = np.array([[150, 142, 128], [88, 84, 80]], float) * rng.uniform(0.9, 1.1)

        self.poster_array = np.array([[(*it[:4], *it[4]) for it in wall] for wall in self.posters])  # (4, 4, 7)

    def render(self, view: _View) -> np.ndarray:
        """The clean plate of a camera without noise, (H, W, 3) uint8 RGB."""
        cam = view.cam
        surf, hit = _room_hits(view.rays, cam.R, cam.center, _ROOM_HALF, _ROOM_HEIGHT)
        out = np.empty((view.h, view.w, 3), np.uint8)
        _shade_room(surf, hit, self.lattices, self.wall_rgb, self.floor_rgb, self.poster_array, _ROOM_HALF, out)
        return out
