"""Side labels held through a sequence: a frame's left and right limbs swapped back by continuity.

The per-frame body model decides left and right from each frame's own facing direction, and now and then
gets one pair of limbs the wrong way round. It places the shoulders and hips on the person's left and
right of that direction, and assigns each arm's and leg's branch (elbow and hand; knee, ankle and foot)
to a side on its own: arms crossed or held together in a guard swap the branches but not the shoulders,
while a wrong facing swaps everything. So a frame has eight labellings: any of the arms' branches, the
legs' branches and the shoulders and hips swapped, or not. A Viterbi pass picks the sequence of
labellings whose keypoints move least from frame to frame, with a small cost for every swap, so a
labelling the neighbours agree with is kept and a turn of the body (which the per-frame labels follow)
is followed too.

Axis legend: F frames, K = 18 keypoints, P = 8 labellings.
"""

from __future__ import annotations

import numpy as np

from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES, MIRROR


def _limb(part_names: tuple[str, ...]) -> list[int]:
    return [INDEX[n] for n in KEYPOINT_NAMES if n.startswith(("left_", "right_")) and n.split("_", 1)[1] in part_names]


#: The keypoints each bit of a labelling swaps: bit 0 the arms' branches, bit 1 the legs', bit 2 the
#: shoulders and hips (the sides of the trunk).
_UNITS = (_limb(("elbow", "hand")), _limb(("knee", "ankle", "foot")), _limb(("shoulder", "hip")))
_UNIT_NAMES = ("arms", "legs", "shoulders and hips")


def _labellings() -> np.ndarray:
    """(P, K) keypoint orders: row ``i`` swaps the units of :data:`_UNITS` whose bits are set in ``i``."""
    out = []
    for i in range(2 ** len(_UNITS)):
        order = np.arange(len(KEYPOINT_NAMES))
        for bit, unit in enumerate(_UNITS):
            if i >> bit & 1:
                order[unit] = np.asarray(MIRROR)[unit]
        out.append(order)
    return np.array(out)


def _labelling_name(i: int) -> str:
    swapped = [name for bit, name in enumerate(_UNIT_NAMES) if i >> bit & 1]
    if not swapped:
        return "as found"
    if len(swapped) == len(_UNITS):
        return "all sides swapped"
    return " and ".join(swapped) + " swapped"


#: The eight labellings of a frame, as keypoint orders (row 0 keeps the frame's own labels). Each unit
#: of keypoints has its own bit, so ``i ^ j`` takes labelling ``i`` to ``j``; row 7 is a frame whose
#: facing was wrong (every side swapped).
LABELLINGS: np.ndarray = _labellings()
#: What each labelling does, for the log.
LABELLING_NAMES: tuple[str, ...] = tuple(_labelling_name(i) for i in range(len(LABELLINGS)))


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
    steps = step_costs(np.asarray(points, float)) if f > 1 else np.zeros((0, len(LABELLINGS), len(LABELLINGS)))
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
