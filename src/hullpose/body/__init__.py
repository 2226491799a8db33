"""The body model: the cleaned skeleton graph labelled as the 18-keypoint human (rules 4-6).

    register              the 18 keypoints of one frame from its skeleton and hull
    Registration          what came out: keypoints with confidences, notes, the stature
    RegistrationParams    the rules' thresholds, in voxels at grid height 256
"""

from hullpose.body.registration import Registration, RegistrationParams, register

__all__ = ["Registration", "RegistrationParams", "register"]
