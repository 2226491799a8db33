"""Online tracking: each frame tracked as it arrives, from the frames before it only (for live use).

:func:`~hullpose.tracking.track` sees the whole sequence at once: it smooths forward and backward and
measures the bones on every frame. A live user has only the frames so far, so :class:`OnlineTracker`
makes the same steps causal, one frame at a time:

- the sides are labelled by the forward pass of the offline Viterbi (the labellings whose limbs move
  least, with the same cost for a swap): each new frame takes the end of the best path so far, and
  the frames of the window are relabelled along that path, so a track that started on the wrong
  sides comes back to the per-frame ones instead of holding the swap;
- the bones are measured on the frames so far (the median, as offline) until ``settle_s`` has passed
  with every bone seen, then re-measured on the evidence the track trusted and held fixed;
- every keypoint's trajectory is smoothed over a trailing window of ``window_s`` with the same robust
  Whittaker fit, whose last sample is a one-sided filter (it follows a constant velocity without lag);
  a wrong bone makes its keypoints weak evidence, as offline;
- the new frame's evidence is refined on the hull (:func:`~hullpose.tracking.track.hull_evidence`, the
  limb-end search sweeping forward only) around that first estimate, and the window smoothed again;
- evidence rejected for longer than ``lost_after_s`` means the track was lost: the window restarts at
  the first rejected frame (``reinitialised``); a frame without evidence is predicted from the ones
  before (``filled``) for at most that long.

With ``lag_s`` > 0 each frame's pose is given that much later, smoothed with the frames after it as
well: less jitter for that much latency. Axis legend: W window rows, K = 18 keypoints.
"""

from __future__ import annotations

import contextlib
from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from hullpose.body.kinematics import Skeleton, forward_kinematics, inverse_kinematics, joint_keypoints
from hullpose.hull.sketch import HullSketch
from hullpose.io.skeleton_file import Motion
from hullpose.tracking.bones import hold_to_lengths, sequence_lengths, stature_of
from hullpose.tracking.labels import LABELLING_NAMES, LABELLINGS, forward_step, step_costs, swap_prior
from hullpose.tracking.smoothing import kept_half, penalty_for_cutoff
from hullpose.tracking.track import DEFAULT_FPS, Tracked, TrackingParams, evidence_weights, held_pose, hold_weights, hull_evidence, rejected_frames, rough_size, smooth_without_borrowed


@dataclass(frozen=True)
class OnlineParams:
    """Settings of :class:`OnlineTracker` on top of :class:`~hullpose.tracking.TrackingParams`, in seconds."""

    #: How long after a frame its pose is given, smoothed with the frames up to then (0: at once, from
    #: the frames before it only, which follows fast motion worse).
    lag_s: float = 0.1
    #: The trailing stretch of frames each new frame is smoothed with.
    window_s: float = 1.0
    #: The bones are held fixed once this much of the sequence has been seen with every bone.
    settle_s: float = 2.0

    def __post_init__(self) -> None:
        if not (self.lag_s >= 0 and self.settle_s >= 0 and self.window_s > 0):
            raise ValueError(f"online tracking needs lag_s >= 0, settle_s >= 0 and window_s > 0, got {self}")
        if self.lag_s >= self.window_s:
            raise ValueError(f"the lag ({self.lag_s} s) must be shorter than the smoothing window ({self.window_s} s)")


class TrackedFrame(NamedTuple):
    """One frame as the online track gives it: (K, 4) keypoints (NaN, confidence 0 without a pose)."""

    frame: int
    keypoints: np.ndarray
    state: str  # "tracked", "filled", "reinitialised" or "untracked"


@dataclass
class _Row:
    """One frame of the trailing window: its evidence (labelled, refined on the hull) and what the track made of it."""

    frame: int
    points: np.ndarray  # (K, 3), NaN where missing
    conf: np.ndarray  # (K,), 0 where missing
    medial: np.ndarray | None
    label: int = 0  # the labelling applied to the frame's own keypoints (row of LABELLINGS)
    back: np.ndarray | None = None  # (P,) for each labelling, the best labelling of the frame with evidence before
    anchor: np.ndarray = field(default_factory=lambda: np.zeros(18, bool))  # trusted or found: the next frame's search starts here
    pose: np.ndarray | None = None  # (K, 3) the track's pose when this row was the newest
    reinitialised: bool = False


class OnlineTracker:
    """Tracks per-frame keypoints one frame at a time; :meth:`result` gathers what it gave.

    ``fps``: frames per second of the frame numbers (None: 30); ``step``: the frame numbers' step
    between samples (a run of every other frame: 2). Feed frames with :meth:`update` in increasing
    order; call :meth:`finish` at the end for the frames a lag still holds back. Every given frame is
    kept for :meth:`result` (~2 KB a frame: about 230 MB an hour at 30 fps); with ``history=False`` none
    is, nor are the frames :attr:`relabelled`, and memory stays bounded however long a live session
    runs (the frames are only returned by :meth:`update` and :meth:`finish`).
    """

    def __init__(
        self, fps: float | None, params: TrackingParams = TrackingParams(), online: OnlineParams = OnlineParams(), *, step: int = 1, history: bool = True
    ) -> None:
        if step < 1:
            raise ValueError(f"the frame step must be at least 1, got {step}")
        if online.lag_s >= params.lost_after_s:
            raise ValueError(f"the lag ({online.lag_s} s) must be shorter than the time a track counts as lost after ({params.lost_after_s} s)")
        rate = (fps or DEFAULT_FPS) / step
        self.params, self.online, self.step = params, online, step
        self._lam = penalty_for_cutoff(params.cutoff_hz, rate)
        self._window = max(3, int(round(online.window_s * rate)))
        self._lag = min(int(round(online.lag_s * rate)), self._window - 1)
        self._settle = max(1, int(round(online.settle_s * rate)))
        self._longest = max(2, int(round(params.lost_after_s * rate)))
        self._gap = max(1, int(round(0.1 * rate)))
        self._rows: list[_Row] = []
        self._pool: list[tuple[np.ndarray, np.ndarray]] = []  # (points, trusted) of the frames the bones are measured on
        self._lengths: np.ndarray | None = None
        self._settled = False
        self._smoothed: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # the last window's fit
        self._since_restart = 0  # frames since the window last restarted
        self._label_cost: np.ndarray | None = None  # (P,) the forward Viterbi cost of each labelling of the last frame with evidence
        self._last_raw: np.ndarray | None = None  # that frame's keypoints as found
        self._history = history
        # the given frames: all of them, or without a history the last few (what finish needs)
        self._out: list[TrackedFrame] | deque[TrackedFrame] = [] if history else deque(maxlen=self._lag + 1)
        self._poses: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # frame -> (root, rotations), with a history
        self.relabelled: dict[int, str] = {}

    @property
    def lengths(self) -> np.ndarray | None:
        """(J,) the bone lengths so far (None until every bone has been seen)."""
        return self._lengths

    def update(self, frame: int, keypoints: np.ndarray | None, medial: np.ndarray | None = None, hull: HullSketch | None = None) -> list[TrackedFrame]:
        """Take frame ``frame``'s per-frame keypoints (K, 4; None or confidence 0 = missing), with its
        medial points and hull sketch when there are any; returns the frames whose pose is now due
        (this one, or with a lag the one ``lag_s`` before)."""
        frame = int(frame)
        if self._rows and frame <= self._rows[-1].frame:
            raise ValueError(f"frames must arrive in increasing order: {frame} after {self._rows[-1].frame}")
        if self._rows and (frame - self._rows[-1].frame) % self.step:
            raise ValueError(f"frame {frame} is not on the step of {self.step} frames from {self._rows[-1].frame}")
        due: list[TrackedFrame] = []
        if self._rows and frame - self._rows[-1].frame > self.step * self._longest:
            due = self.finish()  # no evidence for longer than a lost track: what is held back is given, then afresh
            self._rows = []
        self._append(frame, keypoints, medial)
        pooled = self._measure_bones()
        if self._lengths is None:
            self._smoothed = None
        else:
            self._track_newest(hull, pooled)
        if len(self._rows) > self._lag:
            given = self._give(len(self._rows) - 1 - self._lag)
            self._out.append(given)
            due.append(given)
        return due

    def finish(self) -> list[TrackedFrame]:
        """The frames a lag held back, from the last window's fit."""
        given = {o.frame for o in list(self._out)[-self._lag - 1 :]}
        due = [self._give(i) for i in range(max(0, len(self._rows) - self._lag), len(self._rows)) if self._rows[i].frame not in given]
        self._out.extend(due)
        return due

    def result(self) -> Tracked:
        """Everything given so far as a :class:`~hullpose.tracking.Tracked` (keypoints as given; the motion
        of the posed frames on the final bones). Raises ValueError for a tracker made with ``history=False``."""
        if not self._history:
            raise ValueError("this online tracker keeps no history (history=False): take each frame from update() and finish()")
        frames = [o.frame for o in self._out]
        posed = [o for o in self._out if o.frame in self._poses]
        lengths = self._lengths if self._lengths is not None else np.zeros(20)
        motion = Motion(
            Skeleton(lengths), np.array([o.frame for o in posed], dtype=int),
            np.array([self._poses[o.frame][0] for o in posed]).reshape(-1, 3),
            np.array([self._poses[o.frame][1] for o in posed]).reshape(-1, 20, 3, 3),
            tuple(o.state for o in posed),
        )  # fmt: skip
        return Tracked(
            frames=frames,
            keypoints=np.stack([o.keypoints for o in self._out]) if self._out else np.zeros((0, 18, 4)),
            motion=motion,
            relabelled=dict(self.relabelled),
            filled=[o.frame for o in self._out if o.state == "filled"],
            reinitialised=[o.frame for o in self._out if o.state == "reinitialised"],
            untracked=[o.frame for o in self._out if o.state == "untracked"],
            online_lag_s=self.online.lag_s,
            bones_given=self.params.bones is not None,
        )

    # -- the steps ---------------------------------------------------------------------------------------

    def _append(self, frame: int, keypoints: np.ndarray | None, medial: np.ndarray | None) -> None:
        """The new frame's evidence at the end of the window, the window's labels along the best path."""
        points, conf = np.full((18, 3), np.nan), np.zeros(18)
        if keypoints is not None:
            kp = np.asarray(keypoints, float)
            if kp.shape != (18, 4):
                raise ValueError(f"keypoints must be (18, 4), got {kp.shape}")
            found = (kp[:, 3] > 0) & np.all(np.isfinite(kp[:, :3]), axis=1)
            points[found], conf[found] = kp[found, :3], kp[found, 3]
        row = _Row(frame, points, conf, medial)
        if conf.any():
            self._label(row)
        self._rows.append(row)
        del self._rows[: -self._window]
        if conf.any():
            self._relabel_window()

    def _label(self, row: _Row) -> None:
        """One forward Viterbi step over the new frame's labellings (:func:`~hullpose.tracking.labels.consistent_labels`)."""
        raw = row.points
        size = stature_of(self._lengths) if self._lengths is not None else rough_size(np.stack([r.points for r in self._rows] + [raw]))
        prior = swap_prior(self.params.swap_cost * size)
        if self._label_cost is None or self._last_raw is None:
            cost, back = prior, np.zeros(len(LABELLINGS), int)
        else:
            cost, back = forward_step(self._label_cost, step_costs(np.stack([self._last_raw, raw]))[0], prior)
        self._label_cost, self._last_raw = cost - cost.min(), raw
        row.back = back

    def _relabel_window(self) -> None:
        """The window's frames relabelled along the best path ending at the newest frame's best labelling."""
        label = int(np.argmin(self._label_cost))
        for row in reversed(self._rows):
            if row.back is None:
                continue
            if label != row.label:
                order = LABELLINGS[label ^ row.label]  # from the labelling the row has to the path's
                row.points, row.conf, row.anchor = row.points[order], row.conf[order], row.anchor[order]
                row.pose = None if row.pose is None else row.pose[order]
                row.label = label
            label = int(row.back[label])

    def _measure_bones(self) -> bool:
        """The bones from the frames so far, until they settle; whether the newest frame joined the frames
        they are measured on."""
        if self._settled:
            return False
        if self.params.bones is not None:  # known from an earlier take: nothing to measure
            self._lengths, self._settled = np.array(self.params.bones), True
            return False
        newest = self._rows[-1]
        pooled = bool(newest.conf.any())
        if pooled:
            self._pool.append((newest.points, np.ones(18, bool)))
        pts = np.stack([p for p, _ in self._pool]) if self._pool else np.full((1, 18, 3), np.nan)
        try:
            self._lengths = sequence_lengths(pts)
        except ValueError:
            return pooled  # some bone not seen yet
        with contextlib.suppress(ValueError):  # on the evidence the track trusted, once it saw every bone
            self._lengths = sequence_lengths(pts, np.stack([t for _, t in self._pool]).astype(float))
        if len(self._pool) >= self._settle:
            self._settled = True
            self._pool = []
        return pooled

    def _smooth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The window smoothed: (W, K, 3) positions, (W, K) final weights, the (W, K) evidence weights
        they started from (confidences, times :data:`~hullpose.tracking.track.WEAK_EVIDENCE` for a wrong
        bone, 0 where borrowed) and (W, K) where the evidence was the other side's (:mod:`.borrowed`)."""
        pts = np.stack([r.points for r in self._rows])
        conf = np.stack([r.conf for r in self._rows])
        evidence = evidence_weights(pts, conf, self._lengths, self.params)
        return smooth_without_borrowed(pts, evidence, self._lam, stature_of(self._lengths) * self.params.outlier_scale)

    def _track_newest(self, hull: HullSketch | None, pooled: bool) -> None:
        """Smooth the window, restart it if the track is lost, refine the newest frame's evidence on the
        hull and smooth again."""
        sm, w, evidence, borrowed = self._smooth()
        lost_from = self._lost_from(w, evidence)
        self._since_restart += 1
        if lost_from is not None and self._since_restart > self._longest:  # once per lost stretch
            del self._rows[:lost_from]
            self._rows[-1].reinitialised = True
            self._since_restart = 0
            sm, w, evidence, borrowed = self._smooth()
        newest = self._rows[-1]
        trusted = kept_half(w, evidence) & ~borrowed
        if np.isfinite(sm[-1]).all() and (newest.medial is not None or hull is not None):
            self._refine_on_hull(sm[-1], hold_weights(w[-1], borrowed[-1]), trusted[-1], hull)
            sm, w, evidence, borrowed = self._smooth()
            trusted = kept_half(w, evidence) & ~borrowed
        newest.anchor = newest.anchor | trusted[-1]
        if pooled and not self._settled:  # the bones are measured on the refined evidence, where it was trusted
            self._pool[-1] = (newest.points, trusted[-1] | (newest.conf == 0))
        self._smoothed = (sm, w, borrowed)

    def _lost_from(self, weights: np.ndarray, evidence: np.ndarray) -> int | None:
        """The first row of a stretch of rejected evidence reaching the newest frame and longer than
        ``lost_after_s`` (a few frames that happen to agree do not end it), or None."""
        has, rejected = rejected_frames(weights, evidence, self.params.rejected_below)
        if not rejected[-1]:
            return None
        start, accepted = len(rejected) - 1, 0
        for i in range(len(rejected) - 2, -1, -1):
            if rejected[i]:
                start, accepted = i, 0
            elif has[i]:
                accepted += 1
                if accepted > self._gap:
                    break
        return start if len(rejected) - start > self._longest and start > 0 else None

    def _refine_on_hull(self, estimate: np.ndarray, held: np.ndarray, trusted: np.ndarray, hull: HullSketch | None) -> None:
        """The newest frame's evidence refined on the hull around the first estimate of its pose (held to
        the bones with weights ``held``; :func:`~hullpose.tracking.track.hull_evidence`), the frame before
        anchoring the limb-end search. Unlike offline, a borrowed keypoint's evidence is not replaced by the
        pose: the newest frame's points go on to measure the bones, which would then measure themselves."""
        newest = self._rows[-1]
        pose = hold_to_lengths(estimate[None], held[None], self._lengths)[0]
        prev = self._rows[-2] if len(self._rows) > 1 and self._rows[-2].pose is not None else None
        poses = np.stack([prev.pose if prev else np.full((18, 3), np.nan), pose])
        anchors = np.stack([prev.anchor if prev else np.zeros(18, bool), trusted])
        medial = [prev.medial if prev else None, newest.medial]
        points, conf, found = hull_evidence(
            poses, anchors, self._lengths, np.stack([np.zeros((18, 3)), newest.points]), np.stack([np.zeros(18), newest.conf]),
            medial, [None, hull], directions=(1,), fit_from=1, drop_contradicted=True,
        )  # fmt: skip
        newest.points, newest.conf, newest.anchor = points[1], conf[1], found[1]
        newest.pose = pose

    def _give(self, i: int) -> TrackedFrame:
        """Row ``i`` of the window as a tracked frame, held to the bones, with its joint rotations."""
        row = self._rows[i]
        if self._smoothed is None or not np.isfinite(self._smoothed[0][i]).all():
            return TrackedFrame(row.frame, _no_pose(), "untracked")
        sm, w, borrowed = self._smoothed
        root, rot = inverse_kinematics(held_pose(sm[i][None], hold_weights(w[i], borrowed[i])[None], self._lengths, self.params.limits))
        kp = np.empty((18, 4))
        kp[:, :3] = joint_keypoints(forward_kinematics(Skeleton(self._lengths), root, rot)[0])[0]
        kp[:, 3] = np.where(kept_half(w[i], row.conf) & ~borrowed[i], row.conf, self.params.fitted_confidence)
        row.pose = kp[:, :3].copy()  # where the next frame's limb-end search starts
        if self._history:
            self._poses[row.frame] = (root[0], rot[0])
            if row.label:
                self.relabelled[row.frame] = LABELLING_NAMES[row.label]
        state = "reinitialised" if row.reinitialised else "tracked" if row.conf.any() else "filled"
        return TrackedFrame(row.frame, kp, state)


def frame_step(frames: list[int]) -> int:
    """The step between the frame numbers of a run (their greatest common difference; 1 for one frame)."""
    return max(int(np.gcd.reduce(np.diff(frames))), 1) if len(frames) > 1 else 1


def _no_pose() -> np.ndarray:
    out = np.full((18, 4), np.nan)
    out[:, 3] = 0.0
    return out


def track_online(
    frames: list[int],
    keypoints: np.ndarray,
    fps: float | None,
    params: TrackingParams = TrackingParams(),
    online: OnlineParams = OnlineParams(),
    *,
    medial: list | None = None,
    hulls: list | None = None,
) -> Tracked:
    """A recorded sequence (as :func:`~hullpose.tracking.track` takes it) tracked online, frame by frame:
    what a live run would have given."""
    frames = [int(f) for f in frames]
    tracker = OnlineTracker(fps, params, online, step=frame_step(frames))
    for i, f in enumerate(frames):
        tracker.update(f, keypoints[i], medial[i] if medial is not None else None, hulls[i] if hulls is not None else None)
    tracker.finish()
    return tracker.result()
