"""Side labels held through a sequence: a frame's left and right arms (or legs) swapped back by continuity.

The per-frame body model decides left and right from each frame's own facing direction, and now and then
gets one pair of limbs the wrong way round. Each frame has four labellings (as given, arms swapped, legs
swapped, both); a Viterbi pass picks the sequence of labellings whose limbs move least from frame to frame,
with a small cost for every swap, so a labelling the neighbours agree with is kept and a turn of the body
(which the per-frame labels follow) is followed too.

Axis legend: F frames, K = 18 keypoints, P = 4 labellings.
"""

from __future__ import annotations

import numpy as np

from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES, MIRROR


def _limb(part_names: tuple[str, ...]) -> list[int]:
    return [INDEX[n] for n in KEYPOINT_NAMES if n.startswith(("left_", "right_")) and n.split("_", 1)[1] in part_names]


_ARMS = _limb(("shoulder", "elbow", "hand"))
_LEGS = _limb(("hip", "knee", "ankle", "foot"))


def _labellings() -> np.ndarray:
    """(P, K) keypoint orders: as given, arms swapped, legs swapped, both swapped."""
    out = []
    for swap_legs in (False, True):
        for swap_arms in (False, True):
            order = np.arange(len(KEYPOINT_NAMES))
            for swap, limb in ((swap_arms, _ARMS), (swap_legs, _LEGS)):
                if swap:
                    order[limb] = np.asarray(MIRROR)[limb]
            out.append(order)
    return np.array(out)


#: The four labellings of a frame, as keypoint orders (row 0 keeps the frame's own labels). Row ``i``
#: swaps the arms when bit 0 of ``i`` is set and the legs when bit 1 is, so ``i ^ j`` takes labelling
#: ``i`` to ``j``.
LABELLINGS: np.ndarray = _labellings()
#: What each labelling does, for the log.
LABELLING_NAMES: tuple[str, ...] = ("as found", "arms swapped", "legs swapped", "arms and legs swapped")


def step_costs(points: np.ndarray) -> np.ndarray:
    """(F-1, P, P) mean distance of the keypoints between frame f (labelling p) and f+1 (labelling q).

    ``points`` (F, K, 3) has NaN where a keypoint is missing; pairs with no keypoint in common cost 0."""
    relabelled = points[:, LABELLINGS]  # (F, P, K, 3)
    d = np.linalg.norm(relabelled[:-1, :, None] - relabelled[1:, None, :], axis=-1)  # (F-1, P, P, K)
    seen = np.isfinite(d)
    n = seen.sum(axis=-1)
    return np.where(n > 0, np.where(seen, d, 0).sum(axis=-1) / np.maximum(n, 1), 0.0)


def swap_prior(swap_cost: float) -> np.ndarray:
    """(P,) what each labelling of a frame costs on its own: 0 as found, ``swap_cost`` for any swap."""
    return np.where(np.arange(len(LABELLINGS)) == 0, 0.0, swap_cost)


def forward_step(cost: np.ndarray, steps: np.ndarray, prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One step of the Viterbi forward pass: from (P,) ``cost`` of the frame before's labellings and the
    (P, P) ``steps`` to this frame's (:func:`step_costs`), this frame's (P,) costs and, per labelling, the
    best labelling of the frame before."""
    total = cost[:, None] + steps  # (from, to)
    back = np.argmin(total, axis=0)
    return total[back, np.arange(len(LABELLINGS))] + prior, back


def consistent_labels(points: np.ndarray, swap_cost: float) -> np.ndarray:
    """(F,) the labelling (row of :data:`LABELLINGS`) of each frame that keeps the sides continuous.

    Parameters
    ----------
    points : (F, K, 3) ndarray
        Per-frame keypoints, NaN where missing, consecutive in time.
    swap_cost : float
        What relabelling one frame costs, in the keypoints' units (a mean displacement): labels are only
        changed where that buys more continuity than this.
    """
    f = len(points)
    if f == 0:
        return np.zeros(0, int)
    prior = swap_prior(swap_cost)
    steps = step_costs(np.asarray(points, float)) if f > 1 else np.zeros((0, 4, 4))
    cost = prior.copy()
    back = np.zeros((f, len(LABELLINGS)), int)
    for t in range(1, f):
        cost, back[t] = forward_step(cost, steps[t - 1], prior)
    path = np.empty(f, int)
    path[-1] = int(np.argmin(cost))
    for t in range(f - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path


def apply_labels(keypoints: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(F, K, C) ``keypoints`` with each frame's keypoints reordered by its labelling."""
    return np.take_along_axis(np.asarray(keypoints), LABELLINGS[labels][:, :, None], axis=1)
