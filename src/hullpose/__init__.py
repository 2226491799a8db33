"""hullpose: markerless 3D human motion capture from calibrated multi-camera silhouettes."""

from __future__ import annotations

__version__ = "0.1.0"

from hullpose.thinning import thin

__all__ = ["thin"]
