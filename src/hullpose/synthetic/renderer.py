"""Masks, RGB frames and clean plates of the body, seen by calibrated cameras.

A mask pixel is on iff the ray through the pixel centre (lens distortion included) hits the body
(:mod:`hullpose.synthetic.raycast`). RGB frames shade the body, depth-ordered, over the textured room of
:mod:`hullpose.synthetic.room`, which is deterministic from a seed; the clean plate is the same room
without the person. Sensor noise is seeded by the seed, the frame and the camera.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from hullpose.io.cameras import Camera
from hullpose.synthetic.body import _MATERIAL_NAMES, _MATERIALS, Primitive, _as_primitives
from hullpose.synthetic.raycast import _Body, _View
from hullpose.synthetic.room import _Room

_LIGHT = np.array([0.35, 0.55, 1.0]) / np.linalg.norm([0.35, 0.55, 1.0])


def _shade_body(v: _View, body: _Body, origin: tuple[int, int], hit: np.ndarray, prim: np.ndarray, normals: np.ndarray):
    """Colours (N, 3) uint8 of the hit pixels of a crop at ``origin``: the material, lit and by the view angle."""
    x0, y0 = origin
    n_world = normals[hit] @ v.cam.R  # camera -> world
    ii, jj = np.nonzero(hit)
    xy = v.rays[ii + y0, jj + x0]
    view_dir = np.hstack([xy, np.ones((len(xy), 1), np.float32)]) @ v.cam.R
    view_dir /= np.linalg.norm(view_dir, axis=1, keepdims=True)
    lambert = np.clip(n_world @ _LIGHT, 0, None)
    facing = np.abs(np.sum(n_world * view_dir, axis=1))
    shade = 0.28 + 0.52 * lambert + 0.25 * facing
    base = np.array([_MATERIALS[m] for m in _MATERIAL_NAMES], np.float32)[body.material[prim[hit]]]
    return (np.clip(base * shade[:, None], 0, 255) + 0.5).astype(np.uint8)


class _Renderer:
    """Renders masks, RGB frames and clean plates for a fixed set of cameras."""

    def __init__(self, cameras: Sequence[Camera], seed: int = 0):
        self.views = [_View(c) for c in cameras]
        self.seed = int(seed)
        if self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        self._room: _Room | None = None
        self._bank: dict[tuple, np.ndarray] = {}

    @property
    def room(self) -> _Room:
        if self._room is None:
            self._room = _Room(self.seed)
        return self._room

    def plate(self, i: int) -> np.ndarray:
        v = self.views[i]
        if self.seed not in v.plates:
            v.plates[self.seed] = self.room.render(v)
        return v.plates[self.seed]

    def _noise(self, shape: tuple[int, int], sigma: float, key: tuple) -> tuple[np.ndarray, int, int]:
        """Gaussian sensor noise (sigma grey levels): a per-seed noise bank and a seeded window offset into it."""
        h, w = shape
        bk = (shape, sigma)
        if bk not in self._bank:
            rng = np.random.default_rng([self.seed, 0xB0B, h, w])
            self._bank = {bk: np.round(rng.standard_normal((h + 61, w + 157)) * sigma).astype(np.int16)}
        oy, ox = np.random.default_rng([self.seed, *key]).integers(0, (62, 158))
        return self._bank[bk], int(oy), int(ox)

    def masks(self, prims: list[Primitive]) -> list[np.ndarray]:
        body = _Body(prims)
        return [v.mask(body) for v in self.views]

    def rgb(self, i: int, prims: list[Primitive] | None, noise: float, frame: int, body: _Body | None = None):
        """(RGB image uint8 (H, W, 3), mask bool (H, W) or None) of camera i."""
        v = self.views[i]
        img = self.plate(i).copy()
        mask = None
        if prims is not None:
            body = body or _Body(prims)
            (x0, y0), depth, prim, normals = v.cast(body, True)
            hit = prim >= 0
            mask = np.zeros((v.h, v.w), bool)
            mask[y0 : y0 + hit.shape[0], x0 : x0 + hit.shape[1]] = hit
            if hit.any():
                crop = img[y0 : y0 + hit.shape[0], x0 : x0 + hit.shape[1]]
                crop[hit] = _shade_body(v, body, (x0, y0), hit, prim, normals)
        if noise > 0:
            flat = img.reshape(v.h, v.w * 3)
            bank, oy, ox = self._noise(flat.shape, float(noise), (i, frame + 1))  # the plate is frame -1
            # integer image + rounded noise == rounded (image + noise)
            flat[:] = np.clip(flat.astype(np.int16) + bank[oy : oy + flat.shape[0], ox : ox + flat.shape[1]], 0, 255)
        return img, mask


def render_masks(cameras: Sequence[Camera], pose: Mapping | list | None) -> list[np.ndarray]:
    """Exact silhouettes of the body.

    Parameters
    ----------
    cameras : sequence of Camera
        Cameras with known image sizes.
    pose : dict, list of primitives or None
        A pose (see :mod:`hullpose.synthetic.body`), or the output of
        :func:`~hullpose.synthetic.body.body_primitives`.

    Returns
    -------
    list of (H, W) bool ndarray
        Per camera: True where the ray through the pixel centre (with lens distortion) hits the body.
    """
    return _Renderer(cameras).masks(_as_primitives(pose))


def render_rgb(
    cameras: Sequence[Camera],
    pose: Mapping | list | None = None,
    *,
    seed: int = 0,
    noise: float = 0.0,
    frame: int = 0,
    person: bool = True,
) -> list[np.ndarray]:
    """RGB images of the body (depth-ordered, shaded) in the textured room.

    Parameters
    ----------
    cameras : sequence of Camera
        Cameras with known image sizes.
    pose : dict, list of primitives or None
        A pose or the output of :func:`~hullpose.synthetic.body.body_primitives`; ``None`` is
        :func:`~hullpose.synthetic.body.default_pose`.
    seed : int
        Seed of the room's textures and of the noise.
    noise : float
        Standard deviation of Gaussian sensor noise, grey levels (0 for none).
    frame : int
        Frame index; with the seed and the camera index it selects the noise.
    person : bool
        False renders the clean plate (the room without the person).

    Returns
    -------
    list of (H, W, 3) uint8 ndarray
        RGB (not BGR) images.
    """
    r = _Renderer(cameras, seed)
    prims = _as_primitives(pose) if person else None
    body = _Body(prims) if prims is not None else None
    return [r.rgb(i, prims, noise, frame, body)[0] for i in range(len(r.views))]


def render_background(cameras: Sequence[Camera], *, seed: int = 0, noise: float = 0.0) -> list[np.ndarray]:
    """Clean plates: :func:`render_rgb` without the person, (H, W, 3) uint8 RGB per camera."""
    r = _Renderer(cameras, seed)
    return [r.rgb(i, None, noise, -1)[0] for i in range(len(r.views))]
