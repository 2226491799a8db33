"""The hull stage: silhouettes, the person's bounding box and voxel grid, shape-from-silhouette carving.

Silhouettes
    subtract_background, AdaptiveBackground    from a clean plate, or a model learnt over the video
    fill_small_holes, close_ragged             mask clean-up that a visual hull survives
Grid
    Volume                                     a boolean voxel grid placed in the world
    bounding_box, grid_for_box                 frustum intersection; isotropic grid, 256 on the longest side
Carving
    visual_hull                                box, grid and carving of one frame
    carve                                      the voxels inside (at least K of) the silhouettes
"""

from hullpose.hull.carving import carve, visual_hull
from hullpose.hull.silhouettes import AdaptiveBackground, close_ragged, fill_small_holes, subtract_background
from hullpose.hull.volume import DEFAULT_GRID_HEIGHT, Volume, bounding_box, grid_for_box

__all__ = [
    "DEFAULT_GRID_HEIGHT",
    "AdaptiveBackground",
    "Volume",
    "bounding_box",
    "carve",
    "close_ragged",
    "fill_small_holes",
    "grid_for_box",
    "subtract_background",
    "visual_hull",
]
