"""The skeleton drawn over camera images: bones coloured by side, keypoints found drawn as dots."""

from __future__ import annotations

import cv2
import numpy as np

from hullpose.io.cameras import Camera
from hullpose.io.keypoints import BONES, INDEX


def draw_keypoints(image: np.ndarray, camera: Camera, keypoints: np.ndarray, *, radius: int = 4) -> np.ndarray:
    """The 18-keypoint skeleton projected through ``camera`` and drawn onto a copy of an RGB image.

    Bones of the person's left side are drawn in blue, right side in red, the trunk in green; keypoints
    with confidence 0 are left out.

    Parameters
    ----------
    image : (H, W, 3) ndarray of uint8
        RGB image of that camera.
    camera : Camera
    keypoints : (18, 4) ndarray
        World x, y, z and confidence.
    """
    out = np.ascontiguousarray(image.copy())
    kp = np.asarray(keypoints, float)
    found = kp[:, 3] > 0
    uv = np.full((len(kp), 2), np.nan)
    if found.any():
        uv[found] = camera.project(kp[found, :3])
    colours = {"left": (40, 120, 255), "right": (255, 60, 40), "": (40, 220, 60)}

    def colour(name: str):
        return colours["left"] if name.startswith("left_") else colours["right"] if name.startswith("right_") else colours[""]

    for a, b in BONES:
        pa, pb = uv[INDEX[a]], uv[INDEX[b]]
        if np.all(np.isfinite(pa)) and np.all(np.isfinite(pb)):
            cv2.line(out, tuple(int(round(v)) for v in pa), tuple(int(round(v)) for v in pb), colour(b), 2, cv2.LINE_AA)
    for name, i in INDEX.items():
        if np.all(np.isfinite(uv[i])):
            cv2.circle(out, tuple(int(round(v)) for v in uv[i]), radius, colour(name), -1, cv2.LINE_AA)
    return out
