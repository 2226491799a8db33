"""The built-in motions: a pose dictionary (see :mod:`hullpose.synthetic.body`) per frame."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from hullpose.synthetic.body import _SHANK, _THIGH, default_pose

MOTIONS: tuple[str, ...] = ("stand", "walk", "raise_arms", "squat", "spin")
_SPIN_PERIOD = 2.0  # s per full turn of the ``spin`` motion

_WALK_PERIOD = 1.1  # s per gait cycle (two steps)
_WALK_HIP = (6.0, 19.0)  # hip flexion mean and amplitude, degrees
_WALK_STANCE = 0.55  # fraction of the cycle over which the stance foot sweeps back


def walk_speed(height: float = 1.75) -> float:
    """Forward speed of the ``walk`` motion, m/s (the speed at which the stance foot stays roughly still)."""
    leg = (_THIGH + _SHANK) * height
    mean, amp = _WALK_HIP
    sweep = leg * (math.sin(math.radians(mean + amp)) - math.sin(math.radians(mean - amp)))
    return sweep / (_WALK_STANCE * _WALK_PERIOD)


def _bump(phase: float, a: float, b: float) -> float:
    """A smooth bump, 0 outside [a, b] (phase taken modulo 1) and 1 at its middle."""
    for p in (phase - 1.0, phase, phase + 1.0):
        if a <= p <= b:
            return math.sin(math.pi * (p - a) / (b - a)) ** 2
    return 0.0


def motion_pose(
    motion: str,
    frame: int,
    fps: float = 30.0,
    *,
    height: float = 1.75,
    root: Sequence[float] = (0.0, 0.0),
    yaw: float = 0.0,
) -> dict:
    """The pose of a built-in motion at a frame.

    Parameters
    ----------
    motion : {"stand", "walk", "raise_arms", "squat"}
        ``stand`` is static; ``walk`` walks along the heading at :func:`walk_speed` with alternating legs and
        opposite arm swing (cycle 1.1 s); ``raise_arms`` raises both arms sideways overhead and back (3 s);
        ``squat`` squats to thighs horizontal and back with the feet flat and fixed on the floor (3 s);
        ``spin`` steps in place while turning a full circle counter-clockwise every 2 s, arms held out.
    frame : int
        Frame index; the time is ``frame / fps`` seconds.
    fps : float
        Frames per second.
    height : float
        Person's height, metres.
    root : (x, y)
        Floor position at time 0, metres (the pelvis, or the midpoint of the ankles for ``squat``).
    yaw : float
        Heading, degrees counter-clockwise from +y.

    Returns
    -------
    dict
        A pose for :func:`~hullpose.synthetic.body.pose_keypoints`,
        :func:`~hullpose.synthetic.body.body_primitives` and the renderers.
    """
    if motion not in MOTIONS:
        raise ValueError(f"unknown motion {motion!r}; expected one of {MOTIONS}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    t = frame / fps
    pose = default_pose(height)
    pose["root_yaw"] = float(yaw)
    x, y = float(root[0]), float(root[1])
    relaxed = {"shoulder_abduction": 9.0, "elbow_flexion": 10.0, "hip_abduction": 3.0}
    for side in ("left", "right"):
        for k, v in relaxed.items():
            pose[f"{side}_{k}"] = v

    if motion == "walk":
        dx, dy = _walk(pose, t, height, yaw)
        x, y = x + dx, y + dy
    elif motion == "raise_arms":
        _raise_arms(pose, t)
    elif motion == "squat":
        _squat(pose, t)
    elif motion == "spin":
        _spin(pose, t, height)
    pose["root"] = (x, y, None)
    return pose


def _walk(pose: dict, t: float, height: float, yaw: float) -> tuple[float, float]:
    """Set the gait's joint angles at time ``t``; returns the distance walked along x and y."""
    dist = walk_speed(height) * t
    heading = np.array([-math.sin(math.radians(yaw)), math.cos(math.radians(yaw))])
    phase_left = (t / _WALK_PERIOD) % 1.0
    mean, amp = _WALK_HIP
    pose["spine_lean"] = 4.0
    for side, ph in (("left", phase_left), ("right", (phase_left + 0.5) % 1.0)):
        c = math.cos(2 * math.pi * ph)  # +1 at this leg's heel strike (leg forward)
        hip = mean + amp * c
        knee = 5.0 + 12.0 * _bump(ph, 0.0, 0.35) + 58.0 * _bump(ph, 0.55, 0.95)
        foot_pitch = 8.0 * _bump(ph, 0.85, 1.12) - 22.0 * _bump(ph, 0.42, 0.68)
        pose[f"{side}_hip_flexion"] = hip
        pose[f"{side}_knee_flexion"] = knee
        pose[f"{side}_ankle_flexion"] = foot_pitch - (hip - knee)
        other = "right" if side == "left" else "left"  # the opposite arm swings with this leg
        pose[f"{other}_shoulder_flexion"] = 18.0 * c
        pose[f"{other}_elbow_flexion"] = 20.0 + 10.0 * c
    return dist * heading[0], dist * heading[1]


def _spin(pose: dict, t: float, height: float) -> None:
    """Gait steps without going anywhere, the heading turning 360 degrees every ``_SPIN_PERIOD``."""
    _walk(pose, t, height, 0.0)
    pose["root_yaw"] += 360.0 * t / _SPIN_PERIOD
    pose["spine_lean"] = 0.0
    for side in ("left", "right"):
        pose[f"{side}_shoulder_abduction"] = 40.0


def _raise_arms(pose: dict, t: float) -> None:
    s = 0.5 * (1.0 - math.cos(2 * math.pi * t / 3.0))
    for side in ("left", "right"):
        pose[f"{side}_shoulder_abduction"] = 9.0 + 156.0 * s
        pose[f"{side}_shoulder_flexion"] = 8.0 * s
        pose[f"{side}_elbow_flexion"] = 10.0 - 5.0 * s


def _squat(pose: dict, t: float) -> None:
    s = 0.5 * (1.0 - math.cos(2 * math.pi * t / 3.0))
    pose["anchor"] = "feet"
    pose["spine_lean"] = 35.0 * s
    pose["neck_flexion"] = -25.0 * s
    for side in ("left", "right"):
        hip, knee = 90.0 * s, 110.0 * s
        pose[f"{side}_hip_flexion"] = hip
        pose[f"{side}_hip_abduction"] = 0.0
        pose[f"{side}_knee_flexion"] = knee
        pose[f"{side}_ankle_flexion"] = knee - hip  # keeps the foot flat
        pose[f"{side}_shoulder_flexion"] = 85.0 * s
        pose[f"{side}_shoulder_abduction"] = 9.0 * (1.0 - s)
