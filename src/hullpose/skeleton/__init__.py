"""The skeleton stage: a one-voxel-thin 3D skeleton of the hull, its graph, and rules 1-3 that clean it.

Thinning
    thin                 2-subiteration hybrid thinning (or Palagyi's 6-subiteration), end points kept
    thin_listed          the same, also listing the hull's surface and even voxels and the skeleton's
    top_peaks            anchor voxels (the head's top) that the thinning must keep
Graph
    build_graph, SkeletonGraph    end points, junctions and the voxel paths between them
    simplify, LoopCuts            rules 1-3: prune short branches, merge close junctions, break loops
    SkeletonTree                  what the body model asks of the cleaned tree: paths, arc lengths
Medial points
    medial_points                 a frame's skeleton voxels thinned out: the hull evidence tracking keeps
"""

from hullpose.skeleton.anchors import top_peaks
from hullpose.skeleton.graph import SkeletonGraph, build_graph
from hullpose.skeleton.medial import medial_points
from hullpose.skeleton.simplify import LoopCuts, simplify
from hullpose.skeleton.thinning import thin, thin_listed
from hullpose.skeleton.tree import SkeletonTree

__all__ = ["LoopCuts", "SkeletonGraph", "SkeletonTree", "build_graph", "medial_points", "simplify", "thin", "thin_listed", "top_peaks"]
