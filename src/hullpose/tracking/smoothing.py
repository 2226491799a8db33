"""Robust smoothing of keypoint trajectories, forward and backward at once (no lag).

A Whittaker smoother: the trajectory ``s`` minimises ``sum_t w_t |s_t - y_t|^2 + lam sum_t |s_{t-1} - 2 s_t
+ s_{t+1}|^2``, a penalised least-squares fit of the whole sequence with a penalty on acceleration (one
banded linear solve per coordinate, O(F)). Its response is ``1 / (1 + lam (2 - 2 cos w)^2)``; ``lam`` is set
from a cut-off frequency in hertz and the frame rate, so the smoothing means the same at any fps.
Outliers (a hand placed on the knee for a few frames) are down-weighted by iterating with Cauchy weights on
the residuals; a frame without evidence (weight 0) is filled by the fit.

Axis legend: F frames.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solveh_banded


def penalty_for_cutoff(cutoff_hz: float, fps: float) -> float:
    """The Whittaker penalty whose response falls to one half at ``cutoff_hz`` for samples at ``fps``."""
    if cutoff_hz <= 0 or fps <= 0:
        raise ValueError(f"cut-off and frame rate must be positive, got {cutoff_hz} Hz at {fps} fps")
    w = 2 * np.pi * min(cutoff_hz / fps, 0.5)
    return float(1.0 / (2 - 2 * np.cos(w)) ** 2)


def _second_difference_gram(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The diagonal and the two upper bands of D'D, D the (n-2, n) second-difference matrix (n >= 3):
    each row (1, -2, 1) of D adds (1, 4, 1) to the diagonal, (-2, -2) to the first band, 1 to the second."""
    rows = np.arange(n - 2)
    d0 = np.zeros(n)
    for offset, value in ((0, 1.0), (1, 4.0), (2, 1.0)):
        np.add.at(d0, rows + offset, value)
    d1 = np.zeros(n - 1)
    np.add.at(d1, rows, -2.0)
    np.add.at(d1, rows + 1, -2.0)
    return d0, d1, np.ones(n - 2)


def whittaker(y: np.ndarray, weights: np.ndarray, lam: float) -> np.ndarray:
    """(F, C) the smoothed columns of ``y`` (F, C) with per-sample ``weights`` (F,), 0 = no evidence.

    Needs at least two samples of positive weight when F >= 3 (the fit is a straight line without them)."""
    y = np.asarray(y, float)
    n = len(y)
    w = np.asarray(weights, float)
    if n < 3:
        return y.copy()
    d0, d1, d2 = _second_difference_gram(n)
    ab = np.zeros((3, n))
    ab[2] = w + lam * d0 + 1e-12
    ab[1, 1:] = lam * d1
    ab[0, 2:] = lam * d2
    return solveh_banded(ab, w[:, None] * np.where(w[:, None] > 0, y, 0.0), check_finite=False)


def robust_smooth(y: np.ndarray, weights: np.ndarray, lam: float, scale: float, iterations: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory smoothed with outliers down-weighted, and the weights the evidence ended with.

    Parameters
    ----------
    y : (F, 3) ndarray
        Positions, NaN where missing (weight 0 there).
    weights : (F,) ndarray
        Prior weight of each sample (its confidence).
    lam : float
        Acceleration penalty (:func:`penalty_for_cutoff`).
    scale : float
        Residual (keypoint units) at which a sample's weight halves.

    Returns
    -------
    smoothed : (F, 3) ndarray
    weights : (F,) ndarray
        The prior weights times the final Cauchy factors ``1 / (1 + (r / scale)^2)``.
    """
    y = np.asarray(y, float)
    ok = np.all(np.isfinite(y), axis=1) & (np.asarray(weights) > 0)
    w0 = np.where(ok, weights, 0.0)
    w = w0.copy()
    if ok.sum() < 2:
        return np.where(ok[:, None], y, np.nan), w
    yy = np.where(ok[:, None], y, 0.0)
    s = whittaker(yy, w, lam)
    for _ in range(iterations):
        r = np.linalg.norm(yy - s, axis=1)
        w = w0 / (1 + (r / scale) ** 2)
        s = whittaker(yy, w, lam)
    return s, w
