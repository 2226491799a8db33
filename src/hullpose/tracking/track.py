"""Tracking: the per-frame keypoints of a sequence made into one skeleton moving smoothly through it.

Steps, each in its own module: side labels made continuous (:mod:`.labels`); the person's bone lengths
measured once (:mod:`.bones`); every keypoint's trajectory smoothed forward and backward with outliers
down-weighted (:mod:`.smoothing`; a foot as its offset from its ankle), keypoints whose bone from their
parent has the wrong length counting as weak evidence, and evidence that is the other side's keypoint
left out (:mod:`.borrowed`); the poses held to the bone lengths and to the joints' anatomical ranges (:mod:`.limits`)
and turned into joint rotations (:mod:`hullpose.body.kinematics`); given the frames' medial points, the elbows and knees fitted to the
hull (:mod:`.medial_fit`) and the sequence tracked again. A stretch where the evidence disagrees with the
track for longer than ``lost_after_s`` splits the sequence: the track is lost, and starts again from the
per-frame keypoints after it (``reinitialised``). Frames without evidence between tracked ones are filled
by the fit.

Axis legend: F frames, K = 18 keypoints.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field, replace
from functools import reduce
from typing import Sequence

import numpy as np
from scipy.ndimage import binary_closing, find_objects, label

from hullpose.body.kinematics import JOINT_NAMES, Skeleton, forward_kinematics, inverse_kinematics, joint_keypoints
from hullpose.errors import HullposeError
from hullpose.hull.sketch import HullSketch
from hullpose.io.keypoints import INDEX
from hullpose.io.skeleton_file import Motion
from hullpose.tracking.borrowed import borrowed_evidence
from hullpose.tracking.bones import hold_to_lengths, known_bones, length_outliers, sequence_lengths, stature_of
from hullpose.tracking.labels import LABELLING_NAMES, apply_labels, consistent_labels
from hullpose.tracking.limits import JointLimits, hold_to_limits
from hullpose.tracking.hull_fit import elbows_inside_hull
from hullpose.tracking.medial_fit import fit_to_medial_axis, search_limb_ends
from hullpose.tracking.smoothing import FEET_ON_ANKLES, kept_half, penalty_for_cutoff, smooth_keypoints

#: Frame rate assumed for the smoothing when a capture does not say its own.
DEFAULT_FPS = 30.0
#: What a keypoint of a limb with a wrong bone length weighs, times its confidence.
WEAK_EVIDENCE = 0.1
#: Fewer frames with keypoints than this are not a sequence: their per-frame keypoints stand.
MIN_FRAMES = 2


class TrackingError(HullposeError):
    """The sequence cannot be tracked (too little evidence); its per-frame keypoints stand."""


@dataclass(frozen=True)
class TrackingParams:
    """Settings of :func:`track`. Distances are fractions of the person's stature, so they hold in any unit."""

    #: Cut-off of the trajectory smoothing, Hz: motion slower than this passes (human motion: up to ~6 Hz).
    cutoff_hz: float = 6.0
    #: Residual from the track at which a keypoint's evidence counts half.
    outlier_scale: float = 0.03
    #: A bone this far off the sequence's length makes its far keypoint weak evidence.
    length_tolerance: float = 0.045
    #: What relabelling a frame's left and right limbs costs, as a mean displacement (a share of the body's
    #: size). At 0.02 the arms swapped in the last six frames of a four-camera kick stayed swapped:
    #: relabelling those frames cost more than the one jump they leave (hands 0.7 m apart). 0.015 mends
    #: it and leaves the shared captures' offline tracks, at every 1st, 2nd or 3rd frame, as they were.
    swap_cost: float = 0.015
    #: Evidence rejected for longer than this (seconds) means the track was lost: it restarts after it.
    lost_after_s: float = 0.5
    #: A frame is rejected when its keypoints keep less than this share of their weight on average.
    rejected_below: float = 0.25
    #: Confidence of a keypoint that comes from the fit rather than from its own evidence.
    fitted_confidence: float = 0.3
    #: The joints' anatomical ranges the poses are held to (:mod:`.limits`); None: not held.
    limits: JointLimits | None = JointLimits()
    #: The person's bone lengths, one per joint (:data:`~hullpose.body.kinematics.JOINT_NAMES`, keypoint
    #: units), when known from an earlier take (its ``skeleton.json``); None: measured from the sequence.
    bones: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("cutoff_hz", "outlier_scale", "length_tolerance", "lost_after_s", "fitted_confidence"):
            if not getattr(self, name) > 0:
                raise ValueError(f"tracking parameter {name} must be positive, got {getattr(self, name)}")
        if self.bones is not None:
            object.__setattr__(self, "bones", known_bones(self.bones))


def measured_or_known(points: np.ndarray, params: TrackingParams, weights: np.ndarray | None = None) -> np.ndarray:
    """(J,) the bone lengths to hold: ``params.bones`` when known, else measured on ``points`` (F, K, 3)
    (:func:`~.bones.sequence_lengths`, leaving out evidence whose ``weights`` are under one half)."""
    if params.bones is not None:
        return np.array(params.bones)
    return sequence_lengths(points, weights)


@dataclass
class Tracked:
    """A tracked sequence.

    ``keypoints`` (F, K, 4) for the frames asked for (NaN and confidence 0 where the track has no pose);
    ``motion`` holds the skeleton and its pose in every frame that has one (``states`` say how each was made).
    """

    frames: list[int]
    keypoints: np.ndarray
    motion: Motion
    relabelled: dict[int, str] = field(default_factory=dict)
    filled: list[int] = field(default_factory=list)
    reinitialised: list[int] = field(default_factory=list)
    untracked: list[int] = field(default_factory=list)
    #: Set when tracked online (:mod:`.online`): how long after each frame its pose was given, seconds.
    online_lag_s: float | None = None
    #: Whether the bones were given (:attr:`TrackingParams.bones`) rather than measured on the sequence.
    bones_given: bool = False

    def summary(self) -> dict:
        """What tracking did, as plain JSON values (the ``log.jsonl`` tracking record)."""
        out = {
            "frames": len(self.frames),
            "bone_lengths": {n: round(float(v), 6) for n, v in zip(JOINT_NAMES, self.motion.skeleton.lengths) if v > 0},
            "bones": "given" if self.bones_given else "measured",
            "relabelled": {str(f): how for f, how in self.relabelled.items()},
            "filled": self.filled,
            "reinitialised": self.reinitialised,
            "untracked": self.untracked,
        }
        if self.online_lag_s is not None:
            out["online"] = {"lag_s": self.online_lag_s}
        return out


@dataclass(frozen=True)
class _Timeline:
    """The frames on a regular grid of ``step`` frames from ``first``; ``index`` places each input frame."""

    first: int
    step: int
    length: int

    @classmethod
    def of(cls, frames: list[int]) -> "_Timeline":
        steps = np.diff(frames)
        if np.any(steps <= 0):
            raise ValueError("frames must be increasing")
        step = int(reduce(math.gcd, (int(s) for s in steps), 0)) or 1
        return cls(frames[0], step, (frames[-1] - frames[0]) // step + 1)

    def index(self, frames: list[int]) -> np.ndarray:
        return (np.asarray(frames) - self.first) // self.step

    def frame(self, i: int) -> int:
        return int(self.first + int(i) * self.step)


def track(
    frames: list[int],
    keypoints: np.ndarray,
    fps: float | None,
    params: TrackingParams = TrackingParams(),
    *,
    medial: Sequence[np.ndarray | None] | None = None,
    hulls: Sequence[HullSketch | None] | None = None,
) -> Tracked:
    """Track a sequence's per-frame keypoints (F, K, 4: x, y, z, confidence; confidence 0 = missing).

    ``frames`` increasing; frames between them that are absent are filled where tracked frames surround them.
    ``medial``: each frame's medial points (M, 3), the hull evidence: when given, the first track's elbows
    and knees are fitted to them (:mod:`.medial_fit`) and the sequence is tracked again with those as
    evidence; ``hulls``: each frame's :class:`~hullpose.hull.sketch.HullSketch`, which places the elbows
    the medial axis leaves open inside the hull (:mod:`.hull_fit`). Raises :class:`TrackingError` when
    some bone is never seen with both ends.
    """
    frames = [int(f) for f in frames]
    kp = np.asarray(keypoints, float)
    if kp.shape != (len(frames), 18, 4):
        raise ValueError(f"keypoints must be (F={len(frames)}, 18, 4), got {kp.shape}")
    if not frames:
        raise TrackingError("no frames to track")
    for name, per_frame in (("medial points", medial), ("hull sketches", hulls)):
        if per_frame is not None and len(per_frame) != len(frames):
            raise ValueError(f"{name} for {len(per_frame)} frames, keypoints for {len(frames)}")
    grid = _Timeline.of(frames)
    at = grid.index(frames)
    points, conf = _on_timeline(kp, at, grid.length)
    if int((conf > 0).any(axis=1).sum()) < MIN_FRAMES:
        raise TrackingError(f"fewer than {MIN_FRAMES} frames with keypoints: nothing to track")
    relabelled = _relabel(points, conf, grid, params)
    fps = fps or DEFAULT_FPS
    fit = _fit(points, conf, grid, fps, params)
    if medial is not None or hulls is not None:
        points, conf = _bridged(fit, points, conf, params.fitted_confidence)
        points, conf = _with_hull_evidence(fit, points, conf, _placed(medial, at, grid.length), _placed(hulls, at, grid.length), fps / grid.step)
        fit = _fit(points, conf, grid, fps, params)
    return replace(fit.tracked(frames, at, grid, relabelled), bones_given=params.bones is not None)


def _on_timeline(kp: np.ndarray, at: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, K, 3) positions (NaN where missing) and (T, K) confidences (0 where missing) of keypoints (F, K, 4)
    placed on a timeline of ``length`` frames at rows ``at``."""
    points = np.full((length, 18, 3), np.nan)
    conf = np.zeros((length, 18))
    found = (kp[..., 3] > 0) & np.all(np.isfinite(kp[..., :3]), axis=-1)
    points[at] = np.where(found[..., None], kp[..., :3], np.nan)
    conf[at] = np.where(found, kp[..., 3], 0.0)
    return points, conf


def _bridged(fit: "_Fit", points: np.ndarray, conf: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """The evidence with a pass's borrowed keypoints (:mod:`.borrowed`) replaced by its track, at
    ``confidence``: the hull's search and fit then start from where the keypoint is, not from the other
    side's place."""
    return np.where(fit.borrowed[..., None], fit.keypoints[..., :3], points), np.where(fit.borrowed, confidence, conf)


def _placed(per_frame: Sequence | None, at: np.ndarray, length: int) -> list:
    """Per-frame items (or None) on the timeline: None where a timeline frame has none."""
    out: list = [None] * length
    for i, item in zip(at, per_frame if per_frame is not None else []):
        out[i] = item
    return out


def _with_hull_evidence(fit: "_Fit", points: np.ndarray, conf: np.ndarray, medial: list, hulls: list, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The evidence refined on the hull (:func:`hull_evidence`) around the first track's poses."""
    poses = np.where(fit.posed[:, None, None], fit.keypoints[..., :3], np.nan)
    evidence, new_conf, _ = hull_evidence(poses, fit.trusted, fit.lengths, points, conf, medial, hulls, rate=rate)
    return evidence, new_conf


def hull_evidence(
    poses: np.ndarray,
    trusted: np.ndarray,
    lengths: np.ndarray,
    points: np.ndarray,
    conf: np.ndarray,
    medial: list,
    hulls: list,
    directions: tuple[int, ...] = (1, -1),
    fit_from: int = 0,
    rate: float | None = None,
    drop_contradicted: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The evidence (F, K, 3) ``points`` and (F, K) ``conf`` with a track's elbows and knees fitted to the
    medial axis in place of the per-frame ones, where the fit found them on it; where the track (``poses``
    (F, K, 3), NaN where it has none) did not trust a hand or an ankle, that limb's end searched for on the
    medial axis first (swept through the frames in ``directions``: 1 forward, -1 backward); and the elbows
    of arms still open placed inside the hull. ``fit_from``: the first frame whose middle joints are fitted
    (the online tracker refines its newest frame only; the frame before it only anchors the search);
    ``rate``: the frames' rate, frames a second, when a trusted end that jumped is searched for too
    (offline; online the newest frame's trust comes from the frames before it alone, and searching
    those too made run_4cam's online track worse, 40.3 -> 42.5 mm); ``drop_contradicted``: an untrusted
    end whose tracked limb the medial axis already holds loses its evidence (NaN, confidence 0). Online,
    where no later frame outvotes it, that evidence dragged the track off the limb the hull holds (in a
    deep squat's bottom a hand put on the foot: squat 30.9 -> 23.7 mm); offline the smoothing over both
    sides weighs it, and dropping it cost kick 0.7 mm. Returns the evidence, its confidences and (F, K)
    True where a limb's end was found by the search."""
    stature = stature_of(lengths)
    searched, found, on_axis = search_limb_ends(poses, trusted, medial, lengths, stature, directions=directions, rate=rate)
    if drop_contradicted:
        points, conf = np.where(on_axis[..., None], np.nan, points), np.where(on_axis, 0.0, conf)
    fitted, moved = fit_to_medial_axis(searched, [m if f >= fit_from else None for f, m in enumerate(medial)], lengths, stature)
    new_conf = np.where(found, SEARCHED_CONFIDENCE, np.where(moved, np.maximum(conf, MEDIAL_CONFIDENCE), conf))
    evidence = np.where((moved | found)[..., None], fitted, points)
    evidence, inside = elbows_inside_hull(poses, evidence, new_conf, trusted, moved | found, hulls, lengths)
    return evidence, np.where(inside, SEARCHED_CONFIDENCE, new_conf), found


#: Confidence of an elbow or knee fitted to the medial axis, as evidence for the second track.
MEDIAL_CONFIDENCE = 0.9
#: Confidence of a limb's end found by searching the medial axis (and of the middle joint found with it),
#: and of an elbow placed inside the hull: the track chose it, not the per-frame method, so it counts for half.
SEARCHED_CONFIDENCE = 0.5


@dataclass
class _Fit:
    """One tracking pass over the timeline."""

    lengths: np.ndarray
    keypoints: np.ndarray  # (T, K, 4) on the timeline
    posed: np.ndarray  # (T,) whether the frame has a pose
    states: list[str]
    root: np.ndarray
    rotations: np.ndarray
    trusted: np.ndarray  # (T, K) whether the track kept a keypoint's evidence (at least half its weight)
    borrowed: np.ndarray  # (T, K) evidence taken for the other side's (:mod:`.borrowed`), left out

    def tracked(self, frames: list[int], at: np.ndarray, grid: "_Timeline", relabelled: dict[int, str]) -> Tracked:
        """The pass as the :class:`Tracked` of the frames asked for."""
        posed_frames = np.flatnonzero(self.posed)
        motion = Motion(
            Skeleton(self.lengths), np.array([grid.frame(i) for i in posed_frames], dtype=int),
            self.root, self.rotations, tuple(self.states[i] for i in posed_frames),
        )  # fmt: skip
        asked = set(at.tolist())
        return Tracked(
            frames=frames,
            keypoints=self.keypoints[at],
            motion=motion,
            relabelled=relabelled,
            filled=[grid.frame(i) for i in posed_frames if self.states[i] == "filled" and i in asked],
            reinitialised=[grid.frame(i) for i in posed_frames if self.states[i] == "reinitialised"],
            untracked=[grid.frame(i) for i in at if not self.posed[i]],
        )


def _fit(points: np.ndarray, conf: np.ndarray, grid: "_Timeline", fps: float, params: TrackingParams) -> _Fit:
    """Bones, weak and borrowed evidence, segments, smoothing, the poses held to the bones and their rotations."""
    try:
        lengths = measured_or_known(points, params)
    except ValueError as exc:
        raise TrackingError(f"cannot track: {exc}") from None
    stature = stature_of(lengths)
    lam = penalty_for_cutoff(params.cutoff_hz, fps / grid.step)
    evidence = evidence_weights(points, conf, lengths, params)
    scale = stature * params.outlier_scale
    *first, evidence, borrowed = smooth_without_borrowed(points, evidence, lam, scale)  # the whole timeline in one stretch
    segments, trust = _segments(evidence, first[1], fps / grid.step, params)
    with contextlib.suppress(ValueError):  # measured again on the evidence the first pass trusted, if it saw every bone
        lengths = measured_or_known(points, params, trust)
    smoothed, weights, states = _fit_segments(points, evidence, segments, lam, scale, first)
    posed = np.isfinite(smoothed).all(axis=(1, 2))
    root, rot = inverse_kinematics(held_pose(smoothed[posed], hold_weights(weights, borrowed)[posed], lengths, params.limits))
    out = np.full((grid.length, 18, 4), np.nan)
    out[..., 3] = 0.0
    out[posed, :, :3] = joint_keypoints(forward_kinematics(Skeleton(lengths), root, rot)[0])
    trusted = kept_half(weights, conf) & ~borrowed
    out[posed, :, 3] = np.where(trusted, conf, params.fitted_confidence)[posed]
    return _Fit(lengths, out, posed, states, root, rot, trusted, borrowed)


def evidence_weights(points: np.ndarray, conf: np.ndarray, lengths: np.ndarray, params: TrackingParams) -> np.ndarray:
    """(F, K) the weights the smoothing starts from: the confidences ``conf`` of ``points`` (F, K, 3), times
    :data:`WEAK_EVIDENCE` for a keypoint whose bone from its parent is off the skeleton's ``lengths`` by
    more than the parameters' length tolerance."""
    wrong = length_outliers(points, lengths, params.length_tolerance * stature_of(lengths))
    return conf * np.where(wrong, WEAK_EVIDENCE, 1.0)


def smooth_without_borrowed(points: np.ndarray, evidence: np.ndarray, lam: float, scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every trajectory of ``points`` (F, K, 3) smoothed from its ``evidence`` weights (F, K), a foot about
    its ankle; evidence that is the other side's keypoint (:mod:`.borrowed`, within the outlier
    ``scale``) left out and the trajectories smoothed again without it. Returns the (F, K, 3) positions,
    (F, K) final weights, the evidence weights they started from and (F, K) where evidence was borrowed."""
    sm, w = smooth_keypoints(points, evidence, lam, scale, FEET_ON_ANKLES)
    borrowed = borrowed_evidence(points, evidence, sm, w, scale)
    if borrowed.any():
        evidence = np.where(borrowed, 0.0, evidence)
        sm, w = smooth_keypoints(points, evidence, lam, scale, FEET_ON_ANKLES)
    return sm, w, evidence, borrowed


def hold_weights(weights: np.ndarray, borrowed: np.ndarray) -> np.ndarray:
    """(F, K) how firmly the bones hold each keypoint of a smoothed pose: its final ``weights`` (floored, so
    every keypoint can give way), and fully where its evidence was the other side's (``borrowed``): there
    its track bridges the frames from its neighbours, and what went wrong is the limb's other evidence
    (the elbow the per-frame method placed when it lost the arm), which gives way instead."""
    return np.where(borrowed, 1.0, np.maximum(weights, 0.05))


def held_pose(points: np.ndarray, weights: np.ndarray, lengths: np.ndarray, limits: JointLimits | None) -> np.ndarray:
    """(F, K, 3) smoothed ``points`` held to the skeleton's bone ``lengths`` (moving least where the
    ``weights`` trust them most), then to the joints' ``limits``: the pose inverse kinematics takes."""
    held = hold_to_lengths(points, weights, lengths)
    return held if limits is None else hold_to_limits(held, limits)[0]


def _relabel(points: np.ndarray, conf: np.ndarray, grid: _Timeline, params: TrackingParams) -> dict[int, str]:
    """Swap sides in place where continuity asks for it; returns the frames changed and how."""
    seen = np.flatnonzero((conf > 0).any(axis=1))
    if len(seen) < 2:
        return {}
    cost = params.swap_cost * rough_size(points[seen])
    labels = consistent_labels(points[seen], cost)
    points[seen] = apply_labels(points[seen], labels)
    conf[seen] = apply_labels(conf[seen][..., None], labels)[..., 0]
    return {grid.frame(int(seen[i])): LABELLING_NAMES[lab] for i, lab in enumerate(labels) if lab != 0}


def rough_size(points: np.ndarray) -> float:
    """The body's size for the labelling's swap cost: the median distance from the head to the ankles'
    midpoint (one ankle where the other is missing) over the frames (F, K, 3) with a head and an ankle;
    1 with none."""
    ankles = points[:, [INDEX["left_ankle"], INDEX["right_ankle"]]]
    found = np.isfinite(ankles).all(axis=-1)
    mid = np.where(found[..., None], ankles, 0.0).sum(axis=1) / np.maximum(found.sum(axis=1), 1)[:, None]
    d = np.linalg.norm(points[:, INDEX["head"]] - mid, axis=1)[found.any(axis=1)]
    d = d[np.isfinite(d)]
    rough = float(np.median(d)) if len(d) else 0.0
    return rough if rough > 0 else 1.0


def rejected_frames(weights: np.ndarray, evidence: np.ndarray, below: float) -> tuple[np.ndarray, np.ndarray]:
    """(F,) which frames have evidence, and which of those a robust fit rejected: its final ``weights``
    (F, K) keep less than ``below`` of the frame's ``evidence`` weight (F, K) in all."""
    has = evidence.sum(axis=1) > 0
    kept = np.where(has, weights.sum(axis=1) / np.maximum(evidence.sum(axis=1), 1e-12), 1.0)
    return has, has & (kept < below)


def _segments(evidence: np.ndarray, weights: np.ndarray, rate: float, params: TrackingParams) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Stretches of the timeline tracked on their own, split where the evidence was rejected for longer
    than ``lost_after_s`` (the track is lost there and starts again from the evidence), from the final
    ``weights`` of a first pass over the whole timeline (``rate``: its samples per second); and (F, K) how
    far that pass trusted each keypoint's evidence (1 = fully)."""
    _, rejected = rejected_frames(weights, evidence, params.rejected_below)
    gap = max(1, int(round(0.1 * rate)))  # a few frames that happen to agree do not end a lost stretch
    rejected = binary_closing(np.pad(rejected, gap + 1), np.ones(2 * gap + 1, bool))[gap + 1 : -gap - 1]
    longest = max(2, int(round(params.lost_after_s * rate)))
    runs = find_objects(label(rejected)[0])
    starts = [0] + [run.start for (run,) in runs if run.stop - run.start > longest]
    segments = [(a, b) for a, b in zip(starts, starts[1:] + [len(rejected)]) if b > a]
    return segments, np.where(evidence > 0, weights / np.maximum(evidence, 1e-12), 0.0)


def _fit_segments(points, evidence, segments, lam, scale, whole) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Smoothed positions (NaN outside any tracked stretch), final weights and each frame's state.

    ``whole``: :func:`_smooth_all` of the whole timeline, which is a stretch's own fit when the stretch
    is the whole timeline with evidence at both ends (the usual case: not smoothed again)."""
    sm = np.full(points.shape, np.nan)
    w = np.zeros(evidence.shape)
    states = ["untracked"] * len(points)
    for n, (a, b) in enumerate(segments):
        has = np.flatnonzero(evidence[a:b].sum(axis=1) > 0) + a
        if len(has) < 2:
            continue
        lo, hi = has[0], has[-1] + 1  # no extrapolation past the last evidence
        s, ww = whole if (lo, hi) == (0, len(points)) else smooth_keypoints(points[lo:hi], evidence[lo:hi], lam, scale, FEET_ON_ANKLES)
        sm[lo:hi], w[lo:hi] = s, ww
        for i in range(lo, hi):
            states[i] = "tracked" if evidence[i].sum() > 0 else "filled"
        if n > 0:
            states[lo] = "reinitialised"
    return sm, w, states
