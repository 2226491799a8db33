"""Pictures of a result's accuracy (matplotlib, drawn off-screen): each keypoint's error over time and the
mean error per keypoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hullpose.io.atomic import write_atomically
from hullpose.io.keypoints import KEYPOINT_NAMES


def _side_style(name: str) -> str:
    return "-" if name.startswith("left_") else "--" if name.startswith("right_") else ":"


def plot_keypoint_errors(path: Path, frames: list[int], errors_mm: np.ndarray, *, title: str = "") -> Path:
    """Write a PNG of ``errors_mm`` (F, 18; NaN = missing): the error of every keypoint per frame (left
    solid, right dashed, trunk dotted) above a bar chart of each keypoint's mean error (over the frames
    where it was found) with its share of frames found. Returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    err = np.asarray(errors_mm, float)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 8), height_ratios=(3, 2), layout="constrained")
    colours = plt.get_cmap("tab20")(np.linspace(0, 1, len(KEYPOINT_NAMES)))
    for k, name in enumerate(KEYPOINT_NAMES):
        top.plot(frames, err[:, k], _side_style(name), color=colours[k], lw=1.2, label=name)
    top.set(xlabel="frame", ylabel="error (mm)", title=title or "error per keypoint")
    top.set_ylim(bottom=0)
    top.grid(alpha=0.3)
    top.legend(ncol=6, fontsize=7, loc="upper left")
    found = np.isfinite(err)
    means = np.array([np.nanmean(err[:, k]) if found[:, k].any() else 0.0 for k in range(err.shape[1])])
    bars = bottom.bar(np.arange(len(KEYPOINT_NAMES)), means, color=colours)
    for bar, share in zip(bars, found.mean(axis=0)):
        bottom.annotate(f"{100 * share:.0f}%", (bar.get_x() + bar.get_width() / 2, bar.get_height()), ha="center", va="bottom", fontsize=7)
    bottom.set_xticks(np.arange(len(KEYPOINT_NAMES)), KEYPOINT_NAMES, rotation=45, ha="right", fontsize=8)
    mpjpe = f"MPJPE {np.nanmean(err):.1f} mm" if found.any() else "no keypoint found"
    bottom.set(ylabel="mean error (mm)", title=f"mean error per keypoint (labels: share of frames found); {mpjpe}")
    bottom.grid(axis="y", alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=90, format="png"))
    plt.close(fig)
    return path
