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
from numba import njit

from hullpose.io.keypoints import INDEX

#: Each foot smoothed as its offset from its ankle: at a kick's peak the foot is the fastest point of the
#: body, but it moves a short bone's length about the ankle, so its offset from the ankle's track turns
#: more slowly than its place in the room, and a fast foot is not taken for an outlier and cut short.
FEET_ON_ANKLES: dict[int, int] = {INDEX[f"{side}_foot"]: INDEX[f"{side}_ankle"] for side in ("left", "right")}


def penalty_for_cutoff(cutoff_hz: float, fps: float) -> float:
    """The Whittaker penalty whose response falls to one half at ``cutoff_hz`` for samples at ``fps``,
    for a cut-off up to a quarter of the frame rate.

    Beyond that the discrete second difference saturates towards the Nyquist frequency, and a penalty
    that still put the half at the cut-off would damp motion well below it (at 10 fps a kick's foot
    was cut short by up to 0.9 m). There the penalty falls as the continuous smoothing spline's does,
    with the fourth power of the cut-off (continuous with the rule at a quarter of the rate), so what
    moves slower than the cut-off still passes.
    """
    if cutoff_hz <= 0 or fps <= 0:
        raise ValueError(f"cut-off and frame rate must be positive, got {cutoff_hz} Hz at {fps} fps")
    w = 2 * np.pi * cutoff_hz / fps
    if w <= np.pi / 2:
        return float(1.0 / (2 - 2 * np.cos(w)) ** 2)
    return float(0.25 * (np.pi / 2 / w) ** 4)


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


# The solve is a hand-written LDL' of the five-band matrix in numba rather than scipy's solveh_banded:
# tracking solves ~20 000 small systems per 60-frame sequence, and online tracking a window's worth per
# frame, where scipy's per-call overhead (~40 us) was most of the smoothing's time.
@njit(cache=True)
def _solve_five_band(diag, band1, band2, rhs):  # pragma: no cover - numba
    """x with A x = rhs (n, C), A symmetric positive definite with diagonal ``diag`` (n,), first and
    second upper bands ``band1`` (n-1,) and ``band2`` (n-2,)."""
    n = diag.size
    d = np.empty(n)
    l1 = np.zeros(n)
    l2 = np.zeros(n)
    for i in range(n):
        if i >= 2:
            l2[i] = band2[i - 2] / d[i - 2]
        if i >= 1:
            v = band1[i - 1]
            if i >= 2:
                v -= l2[i] * l1[i - 1] * d[i - 2]
            l1[i] = v / d[i - 1]
        d[i] = diag[i]
        if i >= 1:
            d[i] -= l1[i] * l1[i] * d[i - 1]
        if i >= 2:
            d[i] -= l2[i] * l2[i] * d[i - 2]
    x = rhs.copy()
    for i in range(n):
        if i >= 1:
            x[i] -= l1[i] * x[i - 1]
        if i >= 2:
            x[i] -= l2[i] * x[i - 2]
    for i in range(n):
        x[i] /= d[i]
    for i in range(n - 1, -1, -1):
        if i + 1 < n:
            x[i] -= l1[i + 1] * x[i + 1]
        if i + 2 < n:
            x[i] -= l2[i + 2] * x[i + 2]
    return x


@njit(cache=True)
def _whittaker_kernel(y, w, lam, d0, d1, d2):  # pragma: no cover - numba
    rhs = np.empty_like(y)
    for i in range(y.shape[0]):
        for c in range(y.shape[1]):
            rhs[i, c] = w[i] * y[i, c] if w[i] > 0 else 0.0
    return _solve_five_band(w + lam * d0 + 1e-12, lam * d1, lam * d2, rhs)


@njit(cache=True)
def _robust_kernel(yy, w0, lam, scale, iterations, d0, d1, d2):  # pragma: no cover - numba
    """The Cauchy-reweighted fit of :func:`robust_smooth` (``yy`` 0 where missing)."""
    w = w0.copy()
    s = _whittaker_kernel(yy, w, lam, d0, d1, d2)
    for _ in range(iterations):
        for i in range(len(w)):
            r2 = 0.0
            for c in range(yy.shape[1]):
                r2 += (yy[i, c] - s[i, c]) ** 2
            w[i] = w0[i] / (1 + r2 / scale**2)
        s = _whittaker_kernel(yy, w, lam, d0, d1, d2)
    return s, w


def whittaker(y: np.ndarray, weights: np.ndarray, lam: float) -> np.ndarray:
    """(F, C) the smoothed columns of ``y`` (F, C) with per-sample ``weights`` (F,), 0 = no evidence.

    Needs at least two samples of positive weight when F >= 3 (the fit is a straight line without them)."""
    y = np.asarray(y, float)
    if len(y) < 3:
        return y.copy()
    return _whittaker_kernel(np.ascontiguousarray(y), np.asarray(weights, float), float(lam), *_second_difference_gram(len(y)))


def robust_smooth(
    y: np.ndarray, weights: np.ndarray, lam: float, scale: float, iterations: int = 5, gram: tuple | None = None
) -> tuple[np.ndarray, np.ndarray]:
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
    gram : tuple, optional
        ``_second_difference_gram(F)``, when the caller smooths many trajectories of one length.

    Returns
    -------
    smoothed : (F, 3) ndarray
    weights : (F,) ndarray
        The prior weights times the final Cauchy factors ``1 / (1 + (r / scale)^2)``.
    """
    y = np.asarray(y, float)
    ok = np.all(np.isfinite(y), axis=1) & (np.asarray(weights) > 0)
    w0 = np.where(ok, weights, 0.0).astype(float)
    if ok.sum() < 2:
        return np.where(ok[:, None], y, np.nan), w0
    yy = np.where(ok[:, None], y, 0.0)
    if len(y) < 3:
        return yy, w0
    return _robust_kernel(yy, w0, float(lam), float(scale), iterations, *(gram or _second_difference_gram(len(y))))


def kept_half(weights: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """Where a robust fit kept at least half of a sample's ``prior`` weight (and it had some): the
    evidence the track trusts."""
    return (weights >= 0.5 * np.maximum(prior, 1e-12)) & (prior > 0)


def smooth_keypoints(
    points: np.ndarray, evidence: np.ndarray, lam: float, scale: float, relative: dict[int, int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Every keypoint's trajectory robustly smoothed (:func:`robust_smooth`): ``points`` (F, K, 3) with
    prior weights ``evidence`` (F, K) give (F, K, 3) positions and (F, K) final weights.

    ``relative`` maps a keypoint to the one it is smoothed from (which is not itself in ``relative``): its
    offset from that one's smoothed trajectory is smoothed, not its place in the room (see
    :data:`FEET_ON_ANKLES`), where that trajectory is whole."""
    sm = np.empty(np.shape(points))
    w = np.empty(np.shape(evidence))
    gram = _second_difference_gram(len(sm)) if len(sm) >= 3 else None  # one per length: np.add.at is slow
    relative = relative or {}
    for k in sorted(range(sm.shape[1]), key=lambda k: k in relative):
        base = sm[:, relative[k]] if k in relative else None
        if base is not None and np.isfinite(base).all():
            off, w[:, k] = robust_smooth(points[:, k] - base, evidence[:, k], lam, scale, gram=gram)
            sm[:, k] = base + off
        else:
            sm[:, k], w[:, k] = robust_smooth(points[:, k], evidence[:, k], lam, scale, gram=gram)
    return sm, w
