"""What the registration steps of one pass share: the cleaned skeleton, the hull's cues, the stature.

The steps (:mod:`~hullpose.body.head`, :mod:`~hullpose.body.extremities`, :mod:`~hullpose.body.trunk`,
:mod:`~hullpose.body.limbs`, :mod:`~hullpose.body.sides`) read an :class:`Evidence` and write their
keypoints into an :class:`Estimate`. Everything is in voxel coordinates of the hull's grid until the
registration turns the estimate into world coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hullpose.body.cues import HullCues
from hullpose.body.curves import arc_lengths
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES
from hullpose.skeleton.graph import SkeletonGraph
from hullpose.skeleton.tree import SkeletonTree


@dataclass(frozen=True)
class RegistrationParams:
    """Thresholds of the registration, in voxels at grid height 256 (scaled with the grid)."""

    #: Rule 1: end branches shorter than this (beyond the local hull radius) are removed.
    prune_voxels: float = 8.0
    #: Rule 2: junctions closer than this are merged.
    merge_voxels: float = 8.0
    #: Smoothing (voxels) of branches before curvature is measured.
    smooth_voxels: float = 2.0
    #: A limb is bent when its direction turns by more than this at the joint (degrees).
    bend_degrees: float = 20.0
    #: Rule 3: a branch this long that a loop loses is kept as a branch from its end nearer the head
    #: (a limb resting on the body; 38 voxels: a forearm, 0.15 H, at 256 voxels to the stature).
    loop_limb_voxels: float = 38.0
    #: The grid height these voxel counts refer to.
    reference_grid: int = 256


@dataclass
class Evidence:
    """One registration pass's view of a frame: the cleaned skeleton tree and the hull around it."""

    sg: SkeletonGraph  # the cleaned graph (a tree); the steps may only prune it through ``tree``
    tree: SkeletonTree
    cues: HullCues
    up: np.ndarray  # unit world up (the grid's axes are the world's)
    params: RegistrationParams
    scale: float  # the grid's longest side / params.reference_grid
    ends: list = field(default_factory=list)  # the tree's end nodes
    stature: float = float("nan")  # voxels, once the head and feet are known

    def __post_init__(self) -> None:
        g = self.sg.graph
        if not self.ends:
            self.ends = [n for n in g.nodes if g.degree(n) == 1]

    def end_point(self, n) -> np.ndarray:
        """The voxel (float) of end node ``n``."""
        return self.sg.points[self.sg.graph.nodes[n]["voxels"][0]].astype(float)

    def branch_length(self, n) -> float:
        """Length (voxels) of the end branch of end node ``n``, up to its junction."""
        g = self.sg.graph
        (nb,) = g.neighbors(n)
        return min(d["length"] for d in g[n][nb].values())

    @property
    def smooth(self) -> float:
        """Smoothing of branches before curvature is measured, voxels of this grid."""
        return self.params.smooth_voxels * self.scale

    def curve(self, path_vox: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """A voxel path's points (float) and their arc length."""
        p = self.sg.path_points(path_vox)
        return p, arc_lengths(p)


Joint = tuple[np.ndarray, float]  # a point (voxels) and the confidence it was found with


@dataclass
class Estimate:
    """The keypoints found so far: positions (voxels) and confidences (0: not found)."""

    pos: np.ndarray = field(default_factory=lambda: np.full((len(KEYPOINT_NAMES), 3), np.nan))
    conf: np.ndarray = field(default_factory=lambda: np.zeros(len(KEYPOINT_NAMES)))

    def set(self, name: str, point: np.ndarray, confidence: float) -> None:
        self.pos[INDEX[name]] = point
        self.conf[INDEX[name]] = confidence

    def __getitem__(self, name: str) -> np.ndarray:
        return self.pos[INDEX[name]]

    def found(self, *names: str) -> bool:
        """Whether every one of these keypoints has been found."""
        return all(self.conf[INDEX[n]] > 0 for n in names)

    def confidence(self, name: str) -> float:
        return float(self.conf[INDEX[name]])
