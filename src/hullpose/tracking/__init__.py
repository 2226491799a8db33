"""Tracking: one skeleton with constant bones through a sequence, fitted to the per-frame keypoints."""

from hullpose.tracking.track import DEFAULT_FPS, Tracked, TrackingError, TrackingParams, track

__all__ = ["DEFAULT_FPS", "Tracked", "TrackingError", "TrackingParams", "track"]
