"""Silhouettes from RGB against the given masks, judged by what the hull and the keypoints make of them.

For the shared RGB captures (``raise_hands_rgb``: JPEG frames, ``wave_video``: mp4), every ``--step``-th frame
is reconstructed twice: from the given masks (the reference) and from the images with each way of getting
the background (``--sources``):

* ``plate``: the clean plate image ``background/<cam>.jpg``, with the silhouettes' confidence (only
  confident background carves, one unsure camera outvoted: :func:`hullpose.hull.carving.carve_fused`);
* ``plate-hard``: the same subtraction carved as hard masks (``unsure_views=None``: the earlier behaviour);
* ``video``: a background *video* instead of the plate: a copy of the capture whose ``background/<cam>.mp4``
  holds the plate 15 times with fresh sensor noise (sigma 3 grey levels), read as the per-pixel median;
* ``adaptive``: no plate at all (OpenCV's MOG2 learnt over the capture's own frames).

Per capture and source: silhouette IoU with the masks (the confident silhouette), the hull against the
masks' hull (IoU and the shares of its voxels missed and added, voxel centres looked up in the other
grid), MPJPE, presence, and the median time per image of the silhouettes (decoding included) and per frame
of the hull.

    python benchmarks/bench_rgb_hull.py [--step 3] [--captures raise_hands_rgb,wave_video] [--sources plate,plate-hard,video,adaptive]
    python benchmarks/bench_rgb_hull.py --hull-timing      # the hull stage alone, masks against images, interleaved
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from hullpose.evaluation import evaluate_arrays, ground_truth_of
from hullpose.hull.silhouettes import SubtractionParams, iou
from hullpose.hull.volume import Volume
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.pipeline import PipelineOptions, Reconstructor

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SOURCES = ("plate", "plate-hard", "video", "adaptive")


def hull_agreement(ref: Volume, got: Volume) -> tuple[float, float, float]:
    """IoU of two hulls on different grids, the share of ``ref``'s voxels ``got`` misses, and the share of
    ``got``'s voxels outside ``ref`` (voxel centres looked up in the other grid; volumes in world units)."""
    missed = 1.0 - float(got.contains(ref.points()).mean()) if ref.count else 0.0
    extra = 1.0 - float(ref.contains(got.points()).mean()) if got.count else 0.0
    inter = ref.volume * (1.0 - missed)
    union = ref.volume + got.volume - inter
    return (inter / union if union > 0 else 1.0), missed, extra


def background_video_copy(root: Path, tmp: Path, frames: int = 15, sigma: float = 3.0, seed: int = 0) -> Path:
    """A copy of capture ``root`` (files linked) whose clean plates are mp4 videos of the plate with noise."""
    dst = tmp / root.name
    dst.mkdir()
    for item in root.iterdir():
        if item.name != "background":
            (dst / item.name).symlink_to(item)
    (dst / "background").mkdir()
    rng = np.random.default_rng(seed)
    for plate in sorted((root / "background").iterdir()):
        img = cv2.imread(str(plate))
        h, w = img.shape[:2]
        out = cv2.VideoWriter(str(dst / "background" / f"{plate.stem}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (w, h))
        for _ in range(frames):
            out.write(np.clip(img + rng.normal(0, sigma, img.shape), 0, 255).astype(np.uint8))
        out.release()
    return dst


def _options(source: str, grid: int, subtraction: SubtractionParams = SubtractionParams()) -> PipelineOptions:
    if source == "adaptive":
        return PipelineOptions(grid_height=grid, silhouettes="adaptive", subtraction=subtraction)
    return PipelineOptions(grid_height=grid, silhouettes="subtract", unsure_views=None if source == "plate-hard" else 1, subtraction=subtraction)


def _missing() -> np.ndarray:
    kp = np.full((len(KEYPOINT_NAMES), 4), np.nan)
    kp[:, 3] = 0
    return kp


def measure(root: Path, source: str, frames: list[int], ref_hulls: dict, grid: int, subtraction: SubtractionParams) -> dict:
    """One capture with one background source: the row's numbers."""
    cap = open_capture(root)
    rec = Reconstructor(cap, _options(source, grid, subtraction))
    rec.frame_silhouettes(frames[0])  # warm-up: plates / models, numba compilation
    sil_iou, agree, preds, sil_ms, hull_ms, head = [], [], [], [], [], []
    for f in frames:
        t = time.perf_counter()
        res = rec.keypoints(f)
        preds.append(res.keypoints if res.keypoints is not None else _missing())
        sil_ms.append(res.timings.get("silhouettes", np.nan) * 1e3 / len(cap.cameras))
        hull_ms.append(res.timings.get("hull", np.nan) * 1e3)
        s = rec.frame_silhouettes(f)
        sil_iou += [iou(m, cap.read_mask(i, f)) for i, m in enumerate(s.masks)]
        try:
            agree.append(hull_agreement(ref_hulls[f], rec.hull(s.masks, s.closed_px, s.rects, s.loose, s.loose_rects)))
        except Exception:  # an empty hull: nothing agrees
            agree.append((0.0, 1.0, 0.0))
        del t
    ev = evaluate_arrays(np.stack(preds), ground_truth_of(root, frames))
    a = np.array(agree)
    cap.close()
    return {
        "iou": np.mean(sil_iou), "hull_iou": a[:, 0].mean(), "missed": a[:, 1].mean(), "extra": a[:, 2].mean(),
        "mpjpe": ev.mpjpe_mm, "presence": ev.presence, "head": ev.per_keypoint_mm["head"],
        "sil_ms": np.nanmedian(sil_ms), "hull_ms": np.nanmedian(hull_ms),
    }  # fmt: skip


def reference(root: Path, frames: list[int], grid: int) -> tuple[dict, dict]:
    """The given masks' hulls per frame and their row."""
    cap = open_capture(root)
    rec = Reconstructor(cap, PipelineOptions(grid_height=grid, silhouettes="mask"))
    rec.keypoints(frames[0])
    hulls, preds, sil_ms, hull_ms = {}, [], [], []
    for f in frames:
        res = rec.keypoints(f)
        preds.append(res.keypoints if res.keypoints is not None else _missing())
        sil_ms.append(res.timings["silhouettes"] * 1e3 / len(cap.cameras))
        hull_ms.append(res.timings["hull"] * 1e3)
        hulls[f] = rec.frame_hull(f)
    ev = evaluate_arrays(np.stack(preds), ground_truth_of(root, frames))
    row = {"iou": 1.0, "hull_iou": 1.0, "missed": 0.0, "extra": 0.0, "mpjpe": ev.mpjpe_mm, "presence": ev.presence,
           "head": ev.per_keypoint_mm["head"], "sil_ms": np.median(sil_ms), "hull_ms": np.median(hull_ms)}  # fmt: skip
    return hulls, row


def hull_timing(root: Path, frames: list[int], grid: int, repeats: int = 5) -> tuple[float, float, float]:
    """Median ms of the hull stage alone (:meth:`Reconstructor.hull`) on the same frames, interleaved: from the
    given masks, from the plate subtraction with its confidence, and from the same silhouettes carved hard."""
    cap = open_capture(root)
    masks = Reconstructor(cap, PipelineOptions(grid_height=grid, silhouettes="mask"))
    rgb = Reconstructor(cap, PipelineOptions(grid_height=grid, silhouettes="subtract"))
    sil = {f: (masks.frame_silhouettes(f), rgb.frame_silhouettes(f)) for f in frames}
    t = {"mask": [], "confident": [], "hard": []}
    for _ in range(repeats):
        for m, s in sil.values():
            for key, call in (
                ("mask", lambda: masks.hull(m.masks, m.closed_px, m.rects)),
                ("confident", lambda: rgb.hull(s.masks, s.closed_px, s.rects, s.loose, s.loose_rects)),
                ("hard", lambda: rgb.hull(s.masks, s.closed_px, s.rects)),
            ):
                t0 = time.perf_counter()
                call()
                t[key].append(time.perf_counter() - t0)
    cap.close()
    return tuple(1e3 * float(np.median(t[k])) for k in ("mask", "confident", "hard"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--step", type=int, default=3, help="every STEP-th frame (default: %(default)s)")
    ap.add_argument("--captures", default="raise_hands_rgb,wave_video", help="comma-separated shared RGB captures")
    ap.add_argument("--sources", default=",".join(SOURCES), help=f"comma-separated, of {', '.join(SOURCES)}")
    ap.add_argument("--grid-height", type=int, default=PipelineOptions().grid_height)
    ap.add_argument("--hull-timing", action="store_true", help="only time the hull stage (3 frames, 5 rounds, interleaved)")
    ap.add_argument(
        "--max-brightness", type=float, default=SubtractionParams().max_brightness,
        help="brightness ratio above which a pixel is the person (default: %(default)s); e.g. 1.05: any brightening",
    )  # fmt: skip
    args = ap.parse_args(argv)
    subtraction = SubtractionParams(max_brightness=args.max_brightness)
    if not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    if args.hull_timing:
        print("| capture | hull ms, given masks | image silhouettes with confidence | the same, hard |")
        print("|---|---|---|---|")
        for name in args.captures.split(","):
            frames = open_capture(SHARED / name).frames
            picked = [frames[len(frames) // 6], frames[len(frames) // 2], frames[5 * len(frames) // 6]]
            ms = hull_timing(SHARED / name, picked, args.grid_height)
            print(f"| {name} | {ms[0]:.1f} | {ms[1]:.1f} | {ms[2]:.1f} |", flush=True)
        return 0
    sources = args.sources.split(",")
    unknown = set(sources) - set(SOURCES)
    if unknown:
        ap.error(f"unknown sources {sorted(unknown)}; choose from {SOURCES}")
    print("| capture | silhouettes | frames | silhouette IoU | hull IoU | hull voxels missed % | added % | MPJPE mm | head mm | presence % | ms / image | hull ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.captures.split(","):
            root = SHARED / name
            frames = open_capture(root).frames[:: args.step]
            hulls, row = reference(root, frames, args.grid_height)
            rows = [("given masks", row)]
            for source in sources:
                where = background_video_copy(root, Path(tmp)) if source == "video" else root
                rows.append((source, measure(where, source, frames, hulls, args.grid_height, subtraction)))
                if source == "video":
                    shutil.rmtree(where)
            for label, r in rows:
                print(
                    f"| {name} | {label} | {len(frames)} | {r['iou']:.4f} | {r['hull_iou']:.3f} | {100 * r['missed']:.2f} | {100 * r['extra']:.2f} | "
                    f"{r['mpjpe']:.1f} | {r['head']:.0f} | {100 * r['presence']:.1f} | {r['sil_ms']:.1f} | {r['hull_ms']:.1f} |",
                    flush=True,
                )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
