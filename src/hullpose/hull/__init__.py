"""The hull stage: silhouettes, the person's bounding box and voxel grid, shape-from-silhouette carving.

Silhouettes
    subtract_background, AdaptiveBackground    from a clean plate, or a model learnt over the video
    subtract_confident                         confident person and not-confidently-background, from a plate
    fill_small_holes, close_ragged             mask clean-up that a visual hull survives
Grid
    Volume                                     a boolean voxel grid placed in the world
    bounding_box, grid_for_box                 frustum intersection; isotropic grid, 256 on the longest side
Carving
    visual_hull                                box, grid and carving of one frame
    carve                                      the voxels inside (at least K of) the silhouettes
    carve_fused                                only confident background carves; one unsure camera is outvoted
"""

from hullpose.hull.carving import carve, carve_fused, visual_hull
from hullpose.hull.silhouettes import AdaptiveBackground, close_ragged, fill_small_holes, subtract_background, subtract_confident
from hullpose.hull.volume import DEFAULT_GRID_HEIGHT, Volume, bounding_box, grid_for_box

__all__ = [
    "DEFAULT_GRID_HEIGHT",
    "AdaptiveBackground",
    "Volume",
    "bounding_box",
    "carve",
    "carve_fused",
    "close_ragged",
    "fill_small_holes",
    "grid_for_box",
    "subtract_background",
    "subtract_confident",
    "visual_hull",
]
