"""Synthetic multi-camera captures of an articulated human, with exact silhouettes and ground truth.

Body (``body``, which documents pose dictionaries)
    default_pose, POSE_ANGLES            a neutral pose; the joint angles a pose takes
    pose_keypoints                       the 18 ground-truth keypoints (KEYPOINT_NAMES, BONES) of a pose
    body_primitives, Capsule, Ellipsoid  the body of a pose as capsules and ellipsoids
    body_contains                        whether points lie inside the body
Motions (``motions``)
    MOTIONS, motion_pose                 stand, walk, raise_arms, squat: the pose at a frame
    walk_speed                           the walk's forward speed
Cameras (``cameras``)
    ring_cameras                         calibrated cameras on a ring, focal length fitted to the volume
    perturb_cameras, reprojection_rms    extrinsics wrong by a given RMS reprojection error (seeded)
Rendering (``renderer``, over the ray caster ``raycast`` and the textured ``room``)
    render_masks                         exact silhouettes: a pixel is on iff its ray hits the body
    render_rgb, render_background        shaded frames in a textured room; the clean plates
Captures (``writer``)
    write_capture                        a capture folder that :mod:`hullpose.io.capture` reads
"""

from hullpose.io.keypoints import BONES, KEYPOINT_NAMES
from hullpose.synthetic.body import (
    POSE_ANGLES,
    Capsule,
    Ellipsoid,
    body_contains,
    body_primitives,
    default_pose,
    pose_keypoints,
)
from hullpose.synthetic.cameras import perturb_cameras, reprojection_rms, ring_cameras
from hullpose.synthetic.motions import MOTIONS, motion_pose, walk_speed
from hullpose.synthetic.renderer import render_background, render_masks, render_rgb
from hullpose.synthetic.writer import write_capture

__all__ = [
    "KEYPOINT_NAMES",
    "BONES",
    "MOTIONS",
    "POSE_ANGLES",
    "Capsule",
    "Ellipsoid",
    "default_pose",
    "pose_keypoints",
    "body_primitives",
    "body_contains",
    "motion_pose",
    "walk_speed",
    "ring_cameras",
    "perturb_cameras",
    "reprojection_rms",
    "render_masks",
    "render_rgb",
    "render_background",
    "write_capture",
]
