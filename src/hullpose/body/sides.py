"""Left and right: the person's facing direction, and which limb is on which side of the body.

Toes point forward: each foot's ankle-to-foot direction, weighted by how flat and how low the foot is
(a foot on the floor says more than a kicking one). Knees flex backwards, so a bent knee lies ahead of
its hip-ankle line: a weaker cue, weighted by the bend. Left and right are then the person's own.
"""

from __future__ import annotations

import numpy as np

from hullpose.body.evidence import Estimate
from hullpose.body.limbs import Limb, near_root

#: Facing: the weight of the knees' cue (relative to its weight alone) when the feet give a clear one.
#: Chosen among 1, 0.5, 0.25 and 0 on all shared captures: 0.25 is best on both kick and dance_noisy
#: and changes no other capture by more than 1 mm.
KNEE_WEIGHT_GIVEN_FEET = 0.25

LEG_JOINTS = (("hip", "root"), ("knee", "middle"), ("ankle", "distal"), ("foot", "end"))
ARM_JOINTS = (("shoulder", "root"), ("elbow", "middle"), ("hand", "end"))


def feet_cue(legs: list[Limb], up: np.ndarray, H: float) -> np.ndarray:
    """Sum of the feet's horizontal ankle-to-foot directions, weighted by flatness and by height above the lower foot."""
    ends = [leg.end[0] for leg in legs if leg.end is not None]
    floor = min(float(e @ up) for e in ends) if ends else 0.0
    forward = np.zeros(3)
    for leg in legs:
        if leg.end is not None and leg.distal is not None:
            d = leg.end[0] - leg.distal[0]
            flat = d - (d @ up) * up
            n = np.linalg.norm(d)
            if n > 1e-9:
                lift = (float(leg.end[0] @ up) - floor) / (0.1 * H)
                forward += flat / n * (np.linalg.norm(flat) / n) * np.exp(-lift)
    return forward


def knee_cue(leg: Limb, up: np.ndarray, H: float, feet_strength: float) -> np.ndarray | None:
    """A knee's horizontal offset ahead of its hip-ankle line, weighted against the feet's cue (None
    without the three joints).

    A 5 cm knee offset counts half a flat foot, and a quarter of that when the feet already say where the
    toes point: a raised, kicking knee points wherever the kick goes.
    """
    if leg.middle is None or leg.distal is None or leg.root is None:
        return None
    root, knee = leg.root[0], leg.middle[0]
    line = leg.distal[0] - root
    t = (knee - root) @ line / max(line @ line, 1e-9)
    d = knee - (root + t * line)
    flat = d - (d @ up) * up
    return 0.5 * flat / (0.05 * H) * (KNEE_WEIGHT_GIVEN_FEET if feet_strength > 0.5 else 1.0)


def facing(legs: list[Limb], up: np.ndarray, H: float) -> tuple[np.ndarray, float, str]:
    """The unit direction the person faces (horizontal), the confidence in it, and a note when it is a guess."""
    forward = feet_cue(legs, up, H)
    strength = np.linalg.norm(forward)
    for leg in legs:
        knee = knee_cue(leg, up, H, strength)
        if knee is not None:
            forward += knee
    conf, note = (0.9 if strength > 0.5 else 0.6), ""
    if np.linalg.norm(forward) < 1e-9:
        forward = np.cross(up, np.array([1.0, 0, 0]) if abs(up[0]) < 0.9 else np.array([0, 1.0, 0]))
        conf, note = 0.2, "facing direction unknown: left/right are a guess"
    return forward / np.linalg.norm(forward), conf, note


def left_then_right(limbs: list[Limb], ref: np.ndarray, right: np.ndarray, reach: float | None = None) -> list[Limb]:
    """The two limbs ordered (left, right) by the lateral position of their branches relative to ``ref``.

    The branch as a whole (or its first ``reach`` of arc from the trunk): a proximal joint extrapolated
    from a crooked limb can cross the midline, and so can a hand (arms cross in front of the body).
    """
    if len(limbs) < 2:
        return limbs
    x = [(near_root(limb, reach) - ref) @ right for limb in limbs]
    return limbs if x[0] < x[1] else limbs[::-1]


def assign_sides(est: Estimate, limbs: list[Limb], joints: tuple, confidence: float) -> None:
    """Write the (left, right) limbs' joints into the estimate, their confidences scaled by ``confidence``."""
    for side, limb in zip(("left", "right"), limbs):
        for name, attr in joints:
            joint = getattr(limb, attr)
            if joint is not None:
                est.set(f"{side}_{name}", joint[0], joint[1] * confidence)
