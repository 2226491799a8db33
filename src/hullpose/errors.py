"""Exceptions raised by hullpose.

Every error a user can cause (a bad calibration file, a missing frame, an empty silhouette) is a
:class:`HullposeError`; the CLI prints its message on one line and exits non-zero.
"""

from __future__ import annotations


class HullposeError(Exception):
    """Base class of every error hullpose raises on bad input."""


class CalibrationError(HullposeError):
    """A calibration file is missing, malformed or physically impossible."""


class CaptureError(HullposeError):
    """A capture folder is incomplete or inconsistent (frames, image sizes, unreadable files)."""


class MissingFrameError(CaptureError):
    """One camera lacks a frame the others have (a video that decodes fewer frames than it claims, a
    missing or unreadable image): that frame fails with a note that it was skipped, the run goes on."""


class ReconstructionError(HullposeError):
    """A frame cannot be reconstructed (empty silhouette, disjoint frusta, empty hull)."""


class ResumeError(HullposeError):
    """A run cannot resume from an output folder's ``log.jsonl`` (other options, another capture, a damaged log)."""
