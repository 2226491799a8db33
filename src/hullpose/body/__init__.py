"""The body model: the cleaned skeleton graph labelled as the 18-keypoint human (rules 4-6).

    register              the 18 keypoints of one frame from its skeleton and hull
    Registration          what came out: keypoints with confidences, notes, the stature
    RegistrationParams    the rules' thresholds, in voxels at grid height 256
    Skeleton              a person's bone lengths over the 20-joint hierarchy (``kinematics``: forward and
                          inverse kinematics, the conventions of ``skeleton.json``)
"""

from hullpose.body.kinematics import Skeleton
from hullpose.body.registration import Registration, RegistrationParams, register

__all__ = ["Registration", "RegistrationParams", "Skeleton", "register"]
