"""Accuracy of a result against ground truth: MPJPE, PCK, presence, per-keypoint errors, side swaps, and
over a sequence: acceleration error, frames gone wrong, the spread of the bones' lengths.

Errors are Euclidean distances per keypoint and frame, reported in millimetres (the files' ``units``
say what one coordinate unit is: ``m``, ``cm`` or ``mm``). Each keypoint's mean signed offset is also
given in the person's own axes (forward, to their left, up; from the ground truth's hips and the up
axis): a constant offset there is a difference of definition (where a marker set puts the head's
centre, say), which no tracking removes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hullpose.errors import HullposeError
from hullpose.io.cameras import up_vector
from hullpose.io.keypoints import BONES, INDEX, KEYPOINT_NAMES, MIRROR, read_keypoints

_TO_MM = {"m": 1000.0, "cm": 10.0, "mm": 1.0}
#: Where a capture folder keeps its ground truth, if it has one.
GROUND_TRUTH = Path("gt") / "keypoints3d.json"


@dataclass
class Evaluation:
    """Accuracy summary over the frames present in both files."""

    frames: int
    mpjpe_mm: float
    pck50: float
    pck100: float
    presence: float
    swapped: float  # share of frames whose left/right limbs match the mirrored ground truth better
    per_keypoint_mm: dict[str, float]
    per_keypoint_presence: dict[str, float]
    #: Mean |a_pred - a_gt| over keypoints in three consecutive frames, mm per frame squared (jitter).
    accel_mm: float = float("nan")
    #: Share of frames whose mean keypoint error is over 100 mm (a wrong labelling, a lost head).
    over_100: float = 0.0
    #: The largest standard deviation over the frames of a limb bone's length, mm (0: one skeleton).
    bone_spread_mm: float = float("nan")
    #: Per keypoint, the mean of (prediction - truth) in the person's own axes: forward, to their left,
    #: up (mm; see :func:`person_axes`).
    per_keypoint_offset_mm: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def table(self) -> str:
        lines = [
            f"frames {self.frames}  MPJPE {self.mpjpe_mm:.1f} mm  PCK@50 {100 * self.pck50:.1f} %  "
            f"PCK@100 {100 * self.pck100:.1f} %  presence {100 * self.presence:.1f} %  L/R swapped {100 * self.swapped:.1f} %",
            f"acceleration error {self.accel_mm:.1f} mm/frame²  frames over 100 mm {100 * self.over_100:.1f} %  "
            f"limb bone length spread {self.bone_spread_mm:.1f} mm",
            f"{'keypoint':<16}{'error mm':>10}{'present %':>11}   mean offset mm: {'forward':>8}{'left':>8}{'up':>8}",
        ]
        for n in KEYPOINT_NAMES:
            fwd, left, up = self.per_keypoint_offset_mm.get(n, (np.nan,) * 3)
            lines.append(f"{n:<16}{self.per_keypoint_mm[n]:>10.1f}{100 * self.per_keypoint_presence[n]:>11.1f}{'':>19}{fwd:>8.1f}{left:>8.1f}{up:>8.1f}")
        return "\n".join(lines)


def evaluate_arrays(
    pred: np.ndarray, gt: np.ndarray, *, to_mm: float = 1000.0, frames: list[int] | None = None, up: np.ndarray = np.array([0.0, 0.0, 1.0])
) -> Evaluation:
    """Compare (F, 18, 4) predictions (confidence 0 = missing) with (F, 18, >=3) ground truth.

    ``frames``: the frame numbers of the rows (default: consecutive), for the acceleration error, which
    only uses three frames in a row. ``up``: the world's up direction, for the offsets in the person's axes."""
    pred = np.asarray(pred, float)
    gt = np.asarray(gt, float)[..., :3]
    if pred.shape[:2] != gt.shape[:2]:
        raise ValueError(f"prediction {pred.shape} and ground truth {gt.shape} differ in frames or keypoints")
    present, err = _found_and_errors(pred, gt, to_mm)
    valid = present & np.all(np.isfinite(gt), axis=-1)
    e = err[valid]
    # a frame is swapped when mirroring the prediction's sides brings it closer to the truth
    mirrored = pred[:, list(MIRROR), :3]
    err_m = np.linalg.norm(mirrored - gt, axis=-1) * to_mm
    both = valid & valid[:, list(MIRROR)]
    side = np.array([i for i, n in enumerate(KEYPOINT_NAMES) if n.startswith(("left_", "right_"))])
    swapped = []
    for f in range(len(pred)):
        m = both[f, side]
        if m.any():
            swapped.append(err_m[f, side][m].mean() + 1e-9 < err[f, side][m].mean())
    per_kp = {n: float(np.nanmean(np.where(valid[:, j], err[:, j], np.nan))) if valid[:, j].any() else float("nan") for j, n in enumerate(KEYPOINT_NAMES)}
    per_pres = {n: float(present[:, j].mean()) for j, n in enumerate(KEYPOINT_NAMES)}
    return Evaluation(
        frames=len(pred),
        mpjpe_mm=float(e.mean()) if e.size else float("nan"),
        pck50=float((e <= 50).sum() / valid.size) if valid.size else 0.0,
        pck100=float((e <= 100).sum() / valid.size) if valid.size else 0.0,
        presence=float(present.mean()) if present.size else 0.0,
        swapped=float(np.mean(swapped)) if swapped else 0.0,
        per_keypoint_mm=per_kp,
        per_keypoint_presence=per_pres,
        accel_mm=_acceleration_error(np.where(valid[..., None], pred[..., :3], np.nan), gt, frames) * to_mm,
        over_100=_share_over(err, valid, 100.0),
        bone_spread_mm=_bone_spread(np.where(present[..., None], pred[..., :3], np.nan)) * to_mm,
        per_keypoint_offset_mm=_offsets_in_person_axes(pred[..., :3], gt, valid, up, to_mm),
    )


def person_axes(gt: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, 3) unit forward and left directions of the person in ground truth (F, 18, 3): left along the
    hips (left hip minus right hip) level with the floor, forward = left x up; NaN where the hips are
    missing or one above the other."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    left = gt[:, INDEX["left_hip"]] - gt[:, INDEX["right_hip"]]
    left = left - (left @ up)[:, None] * up
    n = np.linalg.norm(left, axis=1, keepdims=True)
    left = np.where(n > 1e-9, left / np.where(n > 1e-9, n, 1.0), np.nan)
    return np.cross(left, up), left


def _offsets_in_person_axes(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray, up: np.ndarray, to_mm: float) -> dict[str, tuple[float, float, float]]:
    """Per keypoint, the mean (forward, left, up) components of pred - gt over its valid frames, mm."""
    forward, left = person_axes(gt, up)
    up = np.asarray(up, float) / np.linalg.norm(up)
    d = pred - gt
    parts = np.stack([np.einsum("fkc,fc->fk", d, forward), np.einsum("fkc,fc->fk", d, left), d @ up], axis=-1)  # (F, K, 3)
    ok = valid & np.isfinite(parts).all(axis=-1)
    out = {}
    for j, n in enumerate(KEYPOINT_NAMES):
        mean = parts[ok[:, j], j].mean(axis=0) * to_mm if ok[:, j].any() else np.full(3, np.nan)
        out[n] = (float(mean[0]), float(mean[1]), float(mean[2]))
    return out


def symmetric_offsets(offsets_mm: dict[str, tuple[float, float, float]]) -> dict[str, np.ndarray]:
    """Per keypoint, (forward, outward, up) offsets (mm) with each left keypoint's pooled with its right
    one's: outward is to the person's left for a left keypoint and to their right for a right one, so a
    pair set too close together has the same (negative) outward offset on both sides. Centre keypoints
    (head, neck, chest, pelvis) keep theirs, outward being to their left. A side never found (NaN) is
    left out of the pair."""
    out = {}
    for name in KEYPOINT_NAMES:
        pair = [name, KEYPOINT_NAMES[MIRROR[INDEX[name]]]]
        parts = np.array([offsets_mm[n] for n in pair], float) * [[1, _outward(n), 1] for n in pair]
        seen = parts[np.isfinite(parts).all(axis=1)]
        out[name] = seen.mean(axis=0) if len(seen) else np.full(3, np.nan)
    return out


def _outward(name: str) -> float:
    """+1 for keypoints whose outward direction is the person's left (left and centre ones), -1 for right ones."""
    return -1.0 if name.startswith("right_") else 1.0


def without_offsets(pred: np.ndarray, gt: np.ndarray, outward_mm: dict[str, np.ndarray], *, to_mm: float = 1000.0, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """(F, 18, 4) predictions with a constant offset per keypoint taken away: ``outward_mm`` gives it as
    (forward, outward, up) in the person's axes of the (F, 18, 3) ground truth (:func:`person_axes`,
    :func:`symmetric_offsets`), in mm. What is left of the error is not a difference of definition."""
    forward, left = person_axes(np.asarray(gt, float)[..., :3], up)
    up = np.asarray(up, float) / np.linalg.norm(up)
    out = np.array(pred, float, copy=True)
    for j, name in enumerate(KEYPOINT_NAMES):
        fwd, outward, rise = np.asarray(outward_mm[name], float) / to_mm
        out[:, j, :3] -= fwd * forward + outward * _outward(name) * left + rise * up
    return out


def per_keypoint_table(per_capture: dict[str, dict[str, float]]) -> str:
    """A markdown table of per-keypoint errors (mm, whole millimetres): a row per keypoint, a column per
    capture of ``per_capture`` (each an :attr:`Evaluation.per_keypoint_mm`)."""
    cols = list(per_capture)
    lines = ["| keypoint | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    lines += [f"| {k} | " + " | ".join(f"{per_capture[c][k]:.0f}" for c in cols) + " |" for k in KEYPOINT_NAMES]
    return "\n".join(lines)


def _acceleration_error(pred: np.ndarray, gt: np.ndarray, frames: list[int] | None) -> float:
    """Mean |second difference of pred - that of gt| over keypoints finite in three consecutive frames."""
    f = np.arange(len(pred)) if frames is None else np.asarray(frames)
    if len(f) < 3:
        return float("nan")
    row = (f[2:] - f[1:-1] == 1) & (f[1:-1] - f[:-2] == 1)
    a = (pred[2:] - 2 * pred[1:-1] + pred[:-2]) - (gt[2:] - 2 * gt[1:-1] + gt[:-2])
    n = np.linalg.norm(a[row], axis=-1)
    n = n[np.isfinite(n)]
    return float(n.mean()) if n.size else float("nan")


def _share_over(err: np.ndarray, valid: np.ndarray, limit_mm: float) -> float:
    """Share of frames with a valid keypoint whose mean error is over ``limit_mm``."""
    counts = valid.sum(axis=1)
    means = np.where(valid, err, 0).sum(axis=1) / np.maximum(counts, 1)
    has = counts > 0
    return float((means[has] > limit_mm).mean()) if has.any() else 0.0


def _bone_spread(points: np.ndarray) -> float:
    """The largest standard deviation over frames of a limb bone's length (upper arm, forearm, thigh,
    shank, foot; coordinate units), over the frames where both its ends are found."""
    spreads = []
    for a, b in BONES:
        if b.split("_", 1)[-1] in ("elbow", "hand", "knee", "ankle", "foot"):
            d = np.linalg.norm(points[:, INDEX[b]] - points[:, INDEX[a]], axis=-1)
            d = d[np.isfinite(d)]
            if d.size > 1:
                spreads.append(d.std())
    return float(max(spreads)) if spreads else float("nan")


def ground_truth_of(capture: Path, frames: list[int]) -> np.ndarray:
    """(F, 18, 3) the ground-truth keypoints of capture folder ``capture`` (its :data:`GROUND_TRUTH`) in
    ``frames``, in the file's units. Raises :class:`HullposeError` when it has none, or lacks a frame."""
    path = Path(capture) / GROUND_TRUTH
    if not path.is_file():
        raise HullposeError(f"{capture} has no ground truth ({GROUND_TRUTH})")
    gf, gk, _ = read_keypoints(path)
    at = {f: i for i, f in enumerate(gf)}
    missing = [f for f in frames if f not in at]
    if missing:
        raise HullposeError(f"{path} has no frame {missing[0]}" + (f" (nor {len(missing) - 1} more)" if len(missing) > 1 else ""))
    return gk[[at[f] for f in frames]][..., :3]


def evaluate_files(result: Path, ground_truth: Path) -> Evaluation:
    """Evaluate a ``keypoints3d.json`` result against a ground-truth file, on their common frames.

    PCK counts a missing keypoint as wrong; MPJPE is over the keypoints that were found.
    """
    frames, pred, gt, to_mm, up = common_frames(result, ground_truth)
    return evaluate_arrays(pred, gt, to_mm=to_mm, frames=frames, up=up)


def keypoint_errors(result: Path, ground_truth: Path) -> tuple[list[int], np.ndarray]:
    """The common frames and (F, 18) each keypoint's error there, millimetres (NaN where it is missing)."""
    frames, pred, gt, to_mm, _ = common_frames(result, ground_truth)
    present, err = _found_and_errors(pred, gt, to_mm)
    return frames, np.where(present, err, np.nan)


def _found_and_errors(pred: np.ndarray, gt: np.ndarray, to_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """(F, 18) which predicted keypoints were found (confidence > 0, finite), and each one's distance to the
    truth in millimetres."""
    present = (pred[..., 3] > 0) & np.all(np.isfinite(pred[..., :3]), axis=-1)
    return present, np.linalg.norm(pred[..., :3] - gt[..., :3], axis=-1) * to_mm


def common_frames(result: Path, ground_truth: Path) -> tuple[list[int], np.ndarray, np.ndarray, float, np.ndarray]:
    """The frames both files have, the result's and the truth's (F, 18, 4) keypoints there, millimetres
    per unit of their (equal) units, and the result's up direction (its header's ``up``, +z if none)."""
    rf, rk, rh = read_keypoints(result)
    gf, gk, gh = read_keypoints(ground_truth)
    ru, gu = rh.get("units", "m"), gh.get("units", "m")
    if ru != gu:
        raise HullposeError(f"units differ: result in {ru}, ground truth in {gu}")
    common = sorted(set(rf) & set(gf))
    if not common:
        raise HullposeError(f"{result} and {ground_truth} have no frame in common")
    ri = {f: i for i, f in enumerate(rf)}
    gi = {f: i for i, f in enumerate(gf)}
    pred = rk[[ri[f] for f in common]]
    gt = gk[[gi[f] for f in common]]
    try:
        up = up_vector(str(rh.get("up", "+z")))
    except ValueError as exc:
        raise HullposeError(f"{result}: {exc}") from None
    return common, pred, gt, _TO_MM.get(ru, 1.0), up
