"""The ``hullpose`` command line: a thin layer over :mod:`hullpose.pipeline` and friends.

Every default shown by ``--help`` is read from the library (``PipelineOptions``, ``open_capture``,
``write_capture``, ``DEFAULT_GRID_HEIGHT``, ``thinning.METHODS``), so there is one place to change it.
:func:`main` takes ``argv`` and returns the exit code (it never calls ``sys.exit`` itself).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import os
import statistics
import sys
import traceback
from collections import Counter
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table, box
from rich.text import Text

import hullpose
from hullpose.cluster import DEFAULT_BATCH_FRAMES
from hullpose.io.capture import EXCLUDED, Capture, open_capture
from hullpose.io.skeleton_file import read_skeleton
from hullpose.errors import HullposeError, MissingFrameError, ReconstructionError
from hullpose.evaluation import GROUND_TRUTH, evaluate_files, keypoint_errors
from hullpose.pipeline import (
    FRAME_STAGES,
    MIN_PARALLEL_FRAMES,
    SILHOUETTE_SOURCES,
    CaptureRun,
    FrameResult,
    PipelineOptions,
    Reconstructor,
    default_workers,
    parse_frames,
    run_capture,
)
from hullpose.synthetic import MOTIONS, write_capture
from hullpose.tracking import TrackingParams
from hullpose.tracking.bones import known_bones
from hullpose.tracking.online import OnlineParams
from hullpose.skeleton.thinning import METHODS as THINNING_METHODS
from hullpose.hull.volume import DEFAULT_GRID_HEIGHT

EXIT_OK = 0
EXIT_FRAMES_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

#: What ``hullpose run`` and ``hullpose demo`` say once about the keypoints they write.
PER_FRAME_NOTE = "keypoints are per frame (no tracking)"

#: The capture ``hullpose demo`` writes (the CLI's own choice: quick, yet a real 8-camera studio).
DEMO_CAPTURE = {"motion": "walk", "frames": 20, "cameras": 8, "size": (640, 480), "rgb": True, "seed": 0}

EPILOG = f"""\
exit codes:
  {EXIT_OK}    success (every frame reconstructed, possibly with some keypoints missing)
  {EXIT_FRAMES_FAILED}    some frames failed (a corrupt image, a truncated video, an empty silhouette, no
       keypoint found): the run went on, log.jsonl has the stage and reason of each; or the
       frame asked of 'hull' / 'skeleton' cannot be reconstructed (e.g. an empty hull)
  {EXIT_USAGE}    the run cannot start: wrong option, no capture folder, no calibration or cameras,
       an output folder that cannot be written, a Dask scheduler that cannot be reached
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C)

Errors are printed on one line as 'hullpose: error: <message>'; --debug shows the traceback.
"""


# --- defaults read from the library ---------------------------------------------------------------------------
def _dataclass_defaults(cls) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}


def _signature_defaults(func: Callable) -> dict:
    return {k: p.default for k, p in inspect.signature(func).parameters.items() if p.default is not inspect.Parameter.empty}


PIPELINE_DEFAULTS = _dataclass_defaults(PipelineOptions)
OPEN_DEFAULTS = _signature_defaults(open_capture)
SYNTH_DEFAULTS = _signature_defaults(write_capture)
UP_AXES = tuple(sign + axis for axis in "zyx" for sign in "+-")  # the names hullpose.io.cameras.up_vector accepts


# --- small helpers ------------------------------------------------------------------------------------------
def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 640x480, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"image size must be at least 16x16 pixels, got {text!r}")
    return w, h


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected camera names separated by commas, got {text!r}")
    return names


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text}")
    return v


def _positive_float(text: str) -> float:
    v = _number(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return v


def _non_negative_float(text: str) -> float:
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text}")
    return v


def _fmt_size(size) -> str:
    return "?" if size is None else f"{size[0]}x{size[1]}"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def exit_code(results: Sequence[FrameResult]) -> int:
    """0 if no frame failed, else 1."""
    return EXIT_FRAMES_FAILED if any(r.status == "failed" for r in results) else EXIT_OK


def known_fps(cap: Capture) -> tuple[float | None, str]:
    """The capture's frame rate and where it came from: its videos, else ``gt/meta.json``."""
    if cap.fps:
        return float(cap.fps), "video"
    meta = Path(cap.root) / "gt" / "meta.json"
    if meta.is_file():
        try:
            fps = json.loads(meta.read_text()).get("fps")
        except (OSError, ValueError, AttributeError):
            fps = None
        if isinstance(fps, (int, float)) and fps > 0:
            return float(fps), "gt/meta.json"
    return None, ""


# --- the parser ---------------------------------------------------------------------------------------------
class _Formatter(argparse.HelpFormatter):
    """Wraps one-paragraph descriptions to the terminal; keeps multi-line text (the epilog) as written."""

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=32, width=min(100, max(60, _terminal_width())))

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def _terminal_width() -> int:
    import shutil

    return shutil.get_terminal_size((100, 24)).columns


def _add_capture_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("capture")
    g.add_argument("capture", metavar="CAPTURE", help="capture folder (calibration + mask/, images/ or videos/): a path or a file:// URL")
    g.add_argument("--up", choices=UP_AXES, default=OPEN_DEFAULTS["up"], help="world up axis (default: %(default)s)")
    g.add_argument("--units", default=OPEN_DEFAULTS["units"], help="world units of the calibration, written to the results (default: %(default)s)")
    g.add_argument(
        "--exclude-cameras", type=_names, default=(), metavar="NAMES",
        help="calibrated cameras not to use, comma-separated (a camera knocked out of its calibration, say). A camera "
        "with no frames or an unreadable video is left out anyway, with a warning, while 3 cameras remain",
    )  # fmt: skip


def _add_hull_options(p: argparse.ArgumentParser, *, thinning: bool = False) -> None:
    g = p.add_argument_group("visual hull")
    g.add_argument(
        "--grid-height", type=int, default=DEFAULT_GRID_HEIGHT, metavar="N",
        help="voxels along the longest side of the person's bounding box; cost grows ~N^3 (default: %(default)s voxels)",
    )  # fmt: skip
    g.add_argument(
        "--silhouettes", choices=SILHOUETTE_SOURCES, default=PIPELINE_DEFAULTS["silhouettes"],
        help="where silhouettes come from: given masks, clean-plate subtraction, an adaptive video model, "
        "or auto = masks if present, else subtraction, else adaptive (default: %(default)s)",
    )  # fmt: skip
    mv = PIPELINE_DEFAULTS["min_views"]
    g.add_argument(
        "--min-views", type=_positive_int, default=mv, metavar="K",
        help="keep a voxel inside at least K silhouettes, to survive a bad mask "
        f"(default: {'every camera' if mv is None else mv})",
    )  # fmt: skip
    g.add_argument(
        "--conservative", action="store_true", default=PIPELINE_DEFAULTS["conservative"],
        help="test each voxel's projected footprint instead of its centre: a fatter hull, slower (default: off)",
    )  # fmt: skip
    if thinning:
        g.add_argument(
            "--thinning", choices=tuple(THINNING_METHODS), default=PIPELINE_DEFAULTS["thinning"],
            help="3D thinning algorithm (default: %(default)s)",
        )  # fmt: skip


def _add_quiet_option(p: argparse.ArgumentParser) -> None:
    """``-q/--quiet``: errors and the final line saying where the results are, nothing else."""
    p.add_argument(
        "-q", "--quiet", action="store_true",
        help="print only errors (on stderr, including a count of failed frames) and the final line "
        "naming the files written: no progress bar, per-frame status or summary table (default: off)",
    )  # fmt: skip


def _add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--scheduler`` and ``--batch-frames``: frames on an existing Dask cluster."""
    g = p.add_argument_group("cluster")
    g.add_argument(
        "--scheduler", metavar="ADDRESS", default=None,
        help="send the frames to the workers of this Dask scheduler, e.g. tcp://HOST:8786; they open CAPTURE "
        "themselves, so it must be the same path or URL on every machine (default: no cluster)",
    )  # fmt: skip
    g.add_argument(
        "--batch-frames", type=_positive_int, default=DEFAULT_BATCH_FRAMES, metavar="N",
        help="with --scheduler: consecutive frames per task (default: %(default)s)",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks on errors")

    parser = argparse.ArgumentParser(
        prog="hullpose",
        description="Markerless 3D human motion capture from calibrated multi-camera silhouettes: "
        "silhouettes -> visual hull -> 3D thinning -> skeleton graph -> 18 keypoints.",
        epilog=EPILOG + "\nRun 'hullpose COMMAND --help' for the options of a command.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"hullpose {hullpose.__version__}")
    parser.add_argument("--debug", action="store_true", default=False, help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def add(name: str, help_: str, description: str) -> argparse.ArgumentParser:
        return sub.add_parser(
            name, help=help_, description=description, epilog=EPILOG, formatter_class=_Formatter, parents=[common]
        )

    d = add(
        "demo", "write a synthetic capture and reconstruct it (a quick end-to-end check)",
        f"Write a synthetic capture ({DEMO_CAPTURE['cameras']} cameras, {DEMO_CAPTURE['frames']} frames of a "
        f"{DEMO_CAPTURE['motion']}, {_fmt_size(DEMO_CAPTURE['size'])} px) into OUT/capture, run the whole pipeline "
        "into OUT/result and print a summary (frames ok/partial/failed, per-stage times, MPJPE against the ground truth); "
        "then write OUT/result/viewer.html (hullpose view) and an overlay of the middle frame in OUT/result/overlay.",
    )  # fmt: skip
    d.add_argument("out", nargs="?", type=Path, default=Path("hullpose-demo"), metavar="OUT", help="output folder (default: %(default)s)")
    d.add_argument("--grid-height", type=int, default=DEFAULT_GRID_HEIGHT, metavar="N", help="voxels along the longest side of the bounding box (default: %(default)s voxels)")
    _add_quiet_option(d)

    r = add(
        "run", "reconstruct the 18 keypoints of every frame of a capture",
        "Reconstruct a capture frame by frame, then track the sequence as one skeleton; writes OUT/keypoints3d.json "
        "(18 keypoints per frame, tracked), OUT/skeleton.json (bone lengths, joint rotations per frame) and "
        "OUT/log.jsonl (a run header, then one record per frame as it finishes: status, stage reached, reason, "
        "per-stage times, per-frame keypoints; a killed run keeps them, and --resume carries on from them; "
        "last, what tracking did).",
    )  # fmt: skip
    _add_capture_options(r)
    r.add_argument("-o", "--out", type=Path, required=True, metavar="OUT", help="output folder (created)")
    r.add_argument("--frames", metavar="START:STOP[:STEP]", default=None, help="frame indices to reconstruct, Python slice semantics, or one index N (default: all)")
    r.add_argument("--fps", type=_positive_float, default=None, help="frame rate, frames per second, written to the result header (default: from the videos or gt/meta.json)")
    r.add_argument("--no-track", action="store_true", help="keypoints of each frame on its own, as the per-frame method makes them: no tracking, no skeleton.json")
    r.add_argument(
        "--smoothing-hz", type=_positive_float, default=TrackingParams.cutoff_hz, metavar="HZ",
        help="tracking: cut-off of the trajectory smoothing, Hz; lower is smoother, higher follows faster motion (default: %(default)s)",
    )  # fmt: skip
    r.add_argument(
        "--bones", type=Path, default=None, metavar="SKELETON_JSON",
        help="tracking: hold the bones of this skeleton.json (an earlier tracked run of the same person, in the same units) "
        "instead of measuring them on this sequence; steadies an --online run from its first frame",
    )  # fmt: skip
    r.add_argument(
        "--online", action="store_true",
        help="tracking: track each frame as it is reconstructed, from the frames before it only (as a live run would), "
        "instead of the whole sequence at the end; less accurate (see the README)",
    )  # fmt: skip
    r.add_argument(
        "--lag", type=_non_negative_float, default=OnlineParams.lag_s, metavar="S",
        help="with --online: each frame's pose is given S seconds later, smoothed with the frames up to then; 0 = at once (default: %(default)s)",
    )  # fmt: skip
    r.add_argument(
        "--workers", type=_positive_int, default=None, metavar="N",
        help="frames are processed in N parallel processes; 1 = one after another in this process "
        f"(default: the number of usable cores, {default_workers(MIN_PARALLEL_FRAMES)} here; 1 for fewer than {MIN_PARALLEL_FRAMES} frames)",
    )  # fmt: skip
    r.add_argument(
        "--resume", action="store_true",
        help="keep the frames OUT/log.jsonl already holds (e.g. of a killed run) and reconstruct only the others; "
        "refused if they were made from another capture or with other options (default: start over)",
    )  # fmt: skip
    _add_cluster_options(r)
    _add_hull_options(r, thinning=True)
    _add_quiet_option(r)

    i = add("info", "describe a capture: calibration, cameras, sources, frames", "Print what a capture folder holds and any frames missing from some cameras.")
    _add_capture_options(i)

    s = add(
        "synth", "write a synthetic capture with ground truth",
        "Write a synthetic capture of an articulated body seen by ring cameras: EasyMocap calibration, exact masks, "
        "optional RGB frames with clean plates, gt/keypoints3d.json.",
    )  # fmt: skip
    s.add_argument("out", type=Path, metavar="OUT", help="output folder (created; files in it are overwritten)")
    s.add_argument("--motion", choices=MOTIONS, default=SYNTH_DEFAULTS["motion"], help="built-in motion (default: %(default)s)")
    s.add_argument("--frames", type=_positive_int, default=SYNTH_DEFAULTS["frames"], metavar="N", help="number of frames (default: %(default)s)")
    s.add_argument("--cameras", type=_positive_int, default=SYNTH_DEFAULTS["cameras"], metavar="N", help="number of cameras on the ring (default: %(default)s)")
    s.add_argument("--size", type=_size, default=SYNTH_DEFAULTS["size"], metavar="WxH", help=f"image size, pixels (default: {_fmt_size(SYNTH_DEFAULTS['size'])})")
    s.add_argument("--rgb", action=argparse.BooleanOptionalAction, default=SYNTH_DEFAULTS["rgb"], help="also write RGB frames and clean plates (default: %(default)s)")
    s.add_argument("--seed", type=int, default=SYNTH_DEFAULTS["seed"], help="seed of textures and noise (default: %(default)s)")
    s.add_argument("--fps", type=_positive_float, default=SYNTH_DEFAULTS["fps"], help="frame rate, frames per second (default: %(default)s)")
    s.add_argument("--distortion", type=float, default=SYNTH_DEFAULTS["distortion"], metavar="K1", help="radial lens distortion k1 (default: none)")

    h = add(
        "hull", "write the visual hull of one frame as a mesh or a voxel volume",
        "Carve the visual hull of one frame; .ply/.obj get its marching-cubes surface (world units), "
        ".npz the voxel volume (hullpose.hull.volume.Volume.load reads it).",
    )  # fmt: skip
    _add_capture_options(h)
    h.add_argument("--frame", type=int, required=True, metavar="N", help="frame index")
    h.add_argument("-o", "--out", type=Path, required=True, metavar="FILE", help="output file: .ply, .obj or .npz")
    _add_hull_options(h)

    k = add(
        "skeleton", "write the thinned hull (curve skeleton) of one frame",
        "Carve and thin one frame; .ply gets the skeleton voxel centres as a point cloud (world units), .npz the voxel volume.",
    )  # fmt: skip
    _add_capture_options(k)
    k.add_argument("--frame", type=int, required=True, metavar="N", help="frame index")
    k.add_argument("-o", "--out", type=Path, required=True, metavar="FILE", help="output file: .ply or .npz")
    _add_hull_options(k, thinning=True)

    m = add(
        "masks", "write the silhouettes run would carve with, and a contact sheet per frame",
        "Make each frame's silhouettes as 'run' would (given masks, or background subtraction with its confidence) "
        "and write them as OUT/<cam>/<frame>.png (255 = person, 128 = unsure: the other cameras decide, 0 = background), "
        "plus OUT/sheets/<frame>.jpg: every camera's image with the silhouettes outlined (green: person, yellow: unsure; "
        "the masks themselves when the capture has no images).",
    )  # fmt: skip
    _add_capture_options(m)
    m.add_argument("-o", "--out", type=Path, required=True, metavar="OUT", help="output folder (created)")
    m.add_argument("--frames", metavar="START:STOP[:STEP]", default=None, help="frame indices, Python slice semantics, or one index N (default: all)")
    m.add_argument(
        "--silhouettes", choices=SILHOUETTE_SOURCES, default=PIPELINE_DEFAULTS["silhouettes"],
        help="where silhouettes come from, as for run (default: %(default)s)",
    )  # fmt: skip
    _add_quiet_option(m)

    e = add(
        "eval", "compare a result with ground truth: MPJPE, PCK, presence, side swaps",
        "Evaluate OUT/keypoints3d.json (or any keypoints3d.json) against a ground-truth file on their common frames: "
        "MPJPE (mm, over the keypoints found), PCK@50 and @100 mm and presence (missing keypoints count as wrong), "
        "the share of frames with left/right swapped, the acceleration error (mm/frame², jitter), the share of frames "
        "over 100 mm, the spread of the limb bones' lengths (0 for a tracked result), and the error of each keypoint.",
    )  # fmt: skip
    e.add_argument("result", type=Path, metavar="RESULT", help="a result folder (holding keypoints3d.json) or file")
    e.add_argument("ground_truth", type=Path, metavar="GT", help="a capture folder (gt/keypoints3d.json inside) or a ground-truth file")
    e.add_argument("--plot", type=Path, default=None, metavar="FILE.png", help="also draw each keypoint's error over time and the mean error per keypoint (PNG)")
    _add_export_parser(add)
    _add_view_parser(add)
    _add_overlay_parser(add)
    return parser


def _add_overlay_parser(add: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    o = add(
        "overlay", "draw a result's skeleton over the capture's images",
        "Project OUT/keypoints3d.json into the cameras and draw it over their images (or the silhouettes when the "
        "capture has no images): bones blue (left), red (right), green (trunk); keypoints coloured by confidence, "
        "red (0) to green (1). One camera, or all of them tiled; a PNG per frame or one MP4.",
    )  # fmt: skip
    o.add_argument("out", type=Path, metavar="OUT", help="a result folder (keypoints3d.json)")
    o.add_argument("capture", type=Path, metavar="CAPTURE", help="the capture folder the result was made from")
    o.add_argument("-o", "--output", type=Path, default=None, metavar="DIR", help="output folder (default: OUT/overlay)")
    o.add_argument("--frames", metavar="START:STOP[:STEP]", default=None, help="frames to draw, Python slice semantics, or one index N (default: all)")
    o.add_argument("--camera", default=None, metavar="NAME", help="only this camera (default: every camera, tiled)")
    o.add_argument("--video", action="store_true", help="one MP4 video (OpenCV, mp4v) instead of a PNG per frame")
    o.add_argument("--up", choices=UP_AXES, default=OPEN_DEFAULTS["up"], help="world up axis of the capture (default: %(default)s)")
    o.add_argument("--units", default=OPEN_DEFAULTS["units"], help="world units of the calibration (default: %(default)s)")


def _add_view_parser(add: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    v = add(
        "view", "write a self-contained HTML page showing a result in 3D",
        "Write one offline HTML file (no server, no network): the skeleton of every frame (play/pause, frame slider, "
        "drag to orbit, wheel to zoom; #frame=N in the address opens frame N), the floor grid, the capture's cameras "
        "as small frusta and, with --hull, each frame's visual hull as points. The capture is the one OUT/log.jsonl names, "
        "or CAPTURE.",
    )  # fmt: skip
    v.add_argument("out", type=Path, metavar="OUT", help="a result folder (keypoints3d.json; skeleton.json when tracked)")
    v.add_argument("-o", "--output", type=Path, default=None, metavar="FILE", help="output file (default: OUT/viewer.html)")
    v.add_argument("--capture", type=Path, default=None, metavar="CAPTURE", help="capture folder for the cameras and hulls (default: the one OUT/log.jsonl names)")
    v.add_argument("--hull", action="store_true", help="also show each frame's visual hull as points (carves every frame: slower, larger file)")
    v.add_argument("--grid-height", type=int, default=128, metavar="N", help="voxels along the longest side for --hull (default: %(default)s)")


def _add_export_parser(add: Callable[[str, str, str], argparse.ArgumentParser]) -> None:
    from hullpose.export import FORMATS

    x = add(
        "export", "write a result as BVH (animation), TRC (OpenSim), C3D or CSV",
        "Export a result folder. BVH animates OUT/skeleton.json, or, without one (a --no-track run), a skeleton "
        "fitted here to keypoints3d.json (median bone lengths, inverse kinematics; said on stderr); BVH is metres, "
        "Y up, Euler channels Z X Y. TRC, C3D and CSV are the 18 keypoints of keypoints3d.json as markers "
        "(TRC Y up, C3D and CSV in the capture's axes). Missing keypoints are gaps the way each format marks them.",
    )  # fmt: skip
    x.add_argument("out", type=Path, metavar="OUT", help="a result folder (keypoints3d.json; skeleton.json when tracked)")
    x.add_argument("--format", choices=FORMATS, required=True, help="file format")
    x.add_argument("-o", "--output", type=Path, default=None, metavar="FILE", help="output file (default: OUT/motion.FORMAT)")
    x.add_argument("--fps", type=_positive_float, default=None, help="frame rate, frames per second (default: the result's)")


# --- shared pieces of the commands ------------------------------------------------------------------------------
def _open(args, **kw) -> Capture:
    """The capture the arguments name; a warning on stderr for each camera left out because it could not be read."""
    cap = open_capture(args.capture, up=args.up, units=args.units, exclude=getattr(args, "exclude_cameras", ()), **kw)
    err = Console(stderr=True, highlight=False)
    for name, why in cap.left_out.items():
        if why != EXCLUDED:
            err.print(f"hullpose: warning: camera {name} left out ({_one_line(why)}); using the {len(cap.cameras)} others", markup=False, highlight=False, soft_wrap=True)
    return cap


def _options(args, cap: Capture) -> PipelineOptions:
    n = len(cap.cameras)
    if args.min_views is not None and not 1 <= args.min_views <= n:
        raise HullposeError(f"--min-views must be between 1 and the number of cameras ({n}), got {args.min_views}")
    kw = dict(grid_height=args.grid_height, silhouettes=args.silhouettes, min_views=args.min_views, conservative=args.conservative)
    if hasattr(args, "thinning"):
        kw["thinning"] = args.thinning
    try:
        return PipelineOptions(**kw)
    except ValueError as exc:
        raise HullposeError(str(exc)) from None


def _check_frame(cap: Capture, frame: int) -> None:
    if frame not in cap.frames:
        fr = cap.frames
        raise HullposeError(f"--frame {frame} is not in the capture (frames {fr[0]}..{fr[-1]}, {len(fr)} in all)")


class FramesPerSecondColumn(ProgressColumn):
    """The task's speed in frames per second (rich's moving estimate; its last one once finished)."""

    def render(self, task: Task) -> Text:
        speed = task.finished_speed or task.speed
        text = "? frames/s" if speed is None else f"{speed:.1f} frames/s"
        return Text(text, style="progress.data.speed")


def _progress(console: Console) -> Progress:
    """The bar of ``run`` and ``demo``: frames done, the last frame's status, frames/s, time spent and left."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[last]}"),
        FramesPerSecondColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=console,
        disable=not console.is_terminal or console.quiet,
    )


def _chatter(console: Console, quiet: bool) -> Console:
    """The console for everything but errors and the final line: ``console``, or a silent one if ``quiet``."""
    return Console(quiet=True) if quiet else console


def _report_failed(results: Sequence[FrameResult], err: Console) -> None:
    """One line on stderr if frames failed (the only trace of them under ``--quiet``)."""
    failed = sum(r.status == "failed" for r in results)
    if failed:
        _error(err, f"{failed} of {len(results)} frames failed (see log.jsonl for the reason of each)")


def _reconstruct(
    cap: Capture,
    out: Path,
    frames: list[int],
    options: PipelineOptions,
    console: Console,
    workers: int | None = None,
    resume: bool = False,
    tracking: TrackingParams | None = TrackingParams(),
    cluster: dict | None = None,
    online: OnlineParams | None = None,
) -> CaptureRun:
    """Run the capture with a progress bar; ``tracking`` None: per frame only (said once); ``cluster``:
    ``run_capture``'s ``scheduler`` and ``batch_frames`` arguments; ``online``: tracked online."""
    if tracking is None:
        console.print(PER_FRAME_NOTE, highlight=False)
    with _progress(console) as progress:
        task = progress.add_task("frames", total=len(frames), last="")

        def on_frame(res: FrameResult) -> None:
            progress.update(task, advance=1, last=f"frame {res.frame}: {res.status}")

        return run_capture(
            cap, out, frames=frames, options=options, on_frame=on_frame, workers=workers, resume=resume,
            track=tracking is not None, tracking=tracking or TrackingParams(), online=online, **(cluster or {}),
        )  # fmt: skip


def summarize_tracking(run: CaptureRun, console: Console) -> None:
    """One line on what tracking did (or why it did not)."""
    t = run.tracked
    if t is None:
        if run.tracking_note:
            console.print(run.tracking_note, highlight=False)
        return
    how = "tracked: one skeleton" if t.online_lag_s is None else f"tracked online (each frame's pose {t.online_lag_s:g} s later): one skeleton"
    bones = "bones given" if t.bones_given else "bones fixed" if t.online_lag_s is None else "bones measured as it went"
    console.print(
        f"{how} over {len(t.motion.frames)} frames, {bones}; {len(t.relabelled)} frame(s) relabelled, "
        f"{len(t.filled)} filled, {len(t.reinitialised)} reinitialised, {len(t.untracked)} without a pose",
        highlight=False,
    )


def summarize(results: Sequence[FrameResult], console: Console) -> None:
    """Frame counts, median time per stage, and the reasons frames failed."""
    counts = Counter(r.status for r in results)
    console.print(
        f"frames: {len(results)} | ok {counts.get('ok', 0)} | partial {counts.get('partial', 0)} | failed {counts.get('failed', 0)}"
    )
    stages = [*FRAME_STAGES, "total"]
    seen = [s for s in stages if any(s in r.timings for r in results)]
    if seen:
        table = Table("stage", "median ms", "frames", box=box.SIMPLE, show_edge=False, pad_edge=False)
        for s in seen:
            ms = [r.timings[s] * 1000 for r in results if s in r.timings]
            table.add_row(s, f"{statistics.median(ms):.1f}", str(len(ms)))
        console.print(table)
    reasons = Counter((r.stage, r.reason) for r in results if r.status == "failed")
    for (stage, reason), n in reasons.most_common(5):
        console.print(f"  {n} frame(s) failed at {stage or '?'}: {reason}", markup=False, highlight=False)
    if len(reasons) > 5:
        console.print(f"  ... and {len(reasons) - 5} other reasons (see log.jsonl)")


# --- commands -----------------------------------------------------------------------------------------------
def cmd_demo(args, console: Console, err: Console) -> int:
    out: Path = args.out
    final, console = console, _chatter(console, args.quiet)
    cap_dir, res_dir = out / "capture", out / "result"
    spec = DEMO_CAPTURE
    console.print(
        f"writing a synthetic capture: {spec['cameras']} cameras, {spec['frames']} frames of a {spec['motion']}, "
        f"{_fmt_size(spec['size'])} px -> {cap_dir}",
        highlight=False,
    )
    with console.status("rendering"):
        write_capture(cap_dir, **spec)
    cap = open_capture(cap_dir)
    cap.fps, _ = known_fps(cap)
    try:
        options = PipelineOptions(grid_height=args.grid_height)
    except ValueError as exc:
        raise HullposeError(str(exc)) from None
    console.print(f"reconstructing {len(cap.frames)} frames (grid height {options.grid_height}) -> {res_dir}", highlight=False)
    run = _reconstruct(cap, res_dir, cap.frames, options, console)
    results = run.results
    console.print()
    summarize(results, console)
    summarize_tracking(run, console)
    gt = cap_dir / GROUND_TRUTH
    if not gt.is_file():
        console.print("MPJPE: no ground truth")
    elif not any(r.keypoints is not None for r in results):
        console.print("MPJPE: not available, no keypoints were made")
    else:
        ev = evaluate_files(res_dir / "keypoints3d.json", gt)
        console.print(
            f"MPJPE {ev.mpjpe_mm:.1f} mm, PCK@50mm {100 * ev.pck50:.1f} %, PCK@100mm {100 * ev.pck100:.1f} %, "
            f"found {100 * ev.presence:.1f} %, L/R swapped {100 * ev.swapped:.1f} % ({ev.frames} frames)"
        )
    if args.quiet:
        _report_failed(results, err)
    with console.status("writing the viewer and an overlay"):
        viewer, overlay = _demo_pictures(cap, res_dir, min(args.grid_height, 128))
    final.print(
        f"results: {', '.join(str(res_dir / n) for n in _written(run))}; viewer: {viewer} (open it in a browser); overlay: {overlay}",
        highlight=False, soft_wrap=True,
    )  # fmt: skip
    return exit_code(results)


def _demo_pictures(cap: Capture, res_dir: Path, grid_height: int) -> tuple[Path, Path]:
    """The demo's viewer page (with the cameras and hulls) and an overlay of its middle frame on every camera."""
    from hullpose.io.keypoints import read_keypoints
    from hullpose.io.overlay import render_overlays
    from hullpose.view import write_viewer

    viewer = write_viewer(res_dir / "viewer.html", res_dir, Path(cap.root), hull=True, grid_height=grid_height)
    frames, kp, _ = read_keypoints(res_dir / "keypoints3d.json")
    middle = len(frames) // 2
    overlay = render_overlays(cap, res_dir / "overlay", frames=[frames[middle]], keypoints=kp[middle : middle + 1])[0]
    return viewer, overlay


def cmd_run(args, console: Console, err: Console) -> int:
    cap = _open(args)
    for line in cap.frame_report():  # what hullpose info lists in full: the run should not hide it
        err.print(f"hullpose: warning: {line}", markup=False, highlight=False, soft_wrap=True)
    options = _options(args, cap)
    frames = parse_frames(args.frames, cap.frames)
    cap.fps = args.fps or known_fps(cap)[0]
    talk = _chatter(console, args.quiet)
    if args.scheduler is not None and args.workers is not None:
        raise HullposeError("--workers and --scheduler exclude each other: the cluster's workers run the frames")
    cluster = {"scheduler": args.scheduler, "batch_frames": args.batch_frames} if args.scheduler else None
    if args.no_track and args.bones is not None:
        raise HullposeError("--bones and --no-track exclude each other: the bones are the tracking's")
    tracking = None if args.no_track else _tracking_params(args)
    online = _online_params(args, tracking)
    run = _reconstruct(cap, args.out, frames, options, talk, args.workers, args.resume, tracking, cluster, online)
    summarize(run.results, talk)
    summarize_tracking(run, talk)
    if args.quiet:
        _report_failed(run.results, err)
    console.print(f"wrote {', '.join(str(args.out / n) for n in _written(run))}", highlight=False, soft_wrap=True)
    return exit_code(run.results)


def _tracking_params(args) -> TrackingParams:
    bones = None if args.bones is None else _bones_of(args.bones, args.units)
    try:
        return TrackingParams(cutoff_hz=args.smoothing_hz, bones=bones)
    except ValueError as exc:
        raise HullposeError(str(exc)) from None


def _bones_of(path: Path, units: str) -> tuple[float, ...]:
    """The bone lengths of a ``skeleton.json`` given to ``--bones``, which must be in the run's ``units``."""
    motion, meta = read_skeleton(path)
    if meta["units"] != units:
        raise HullposeError(f"{path}: its bones are in {meta['units']!r}, this run's units are {units!r} (--units)")
    try:
        return known_bones(motion.skeleton.lengths)
    except ValueError as exc:
        raise HullposeError(f"{path}: {exc}") from None


def _online_params(args, tracking: TrackingParams | None) -> OnlineParams | None:
    """The online tracking's settings, None for a run tracked offline; refuses options that do not fit."""
    if not args.online:
        if args.lag != OnlineParams.lag_s:
            raise HullposeError("--lag needs --online: an offline track smooths the whole sequence, with no lag")
        return None
    if tracking is None:
        raise HullposeError("--online and --no-track exclude each other")
    try:
        online = OnlineParams(lag_s=args.lag)
        if online.lag_s >= tracking.lost_after_s:
            raise ValueError(f"--lag must be under {tracking.lost_after_s} s, the time after which a track counts as lost")
    except ValueError as exc:
        raise HullposeError(str(exc)) from None
    return online


def _written(run: CaptureRun) -> list[str]:
    """The files a run wrote into its output folder."""
    return ["keypoints3d.json", *(["skeleton.json"] if run.tracked is not None else []), "log.jsonl"]


#: How ``hullpose info`` names each silhouette source.
SOURCE_NAMES = {
    "mask": "given masks (mask/<cam>/), used as they are",
    "subtract": "background subtraction against the clean plates (background/<cam>.*), with confidence",
    "adaptive": "an adaptive background model learnt over the frames (no clean plates), with confidence",
}


def _silhouettes_used(cap: Capture) -> str:
    """What ``hullpose run`` (``--silhouettes auto``) will carve with, or why it cannot."""
    try:
        source = Reconstructor(cap, PipelineOptions()).source
    except HullposeError as exc:
        return f"none: {exc}"
    return f"run uses {SOURCE_NAMES[source]}"


def cmd_info(args, console: Console) -> int:
    cap = _open(args, count_frames=True)  # a video's container may claim frames that do not decode
    frames = cap.frames
    fps, fps_src = known_fps(cap)
    gt = Path(cap.root) / GROUND_TRUTH
    console.print(f"capture      {cap.root}", highlight=False)
    console.print(f"calibration  {cap.calibration_format}, {len(cap.cameras)} cameras, units {cap.cameras.units}, up {cap.cameras.up}", highlight=False)
    for name, why in cap.left_out.items():
        console.print(f"left out     camera {name}: {why}", markup=False, highlight=False)
    console.print(f"frames       {len(frames)} common to all cameras ({frames[0]}..{frames[-1]})", highlight=False)
    console.print(f"fps          {f'{fps:g} ({fps_src})' if fps else 'unknown'}", highlight=False)
    pictures = "images" if all(s.images for s in cap.sources) else "videos" if all(s.video for s in cap.sources) else "images/videos"
    have = [name for name, ok in (("masks", cap.has_masks), (pictures, cap.has_images), ("clean plates", cap.has_backgrounds)) if ok]
    console.print(f"sources      {', '.join(have) if have else 'incomplete (no source every camera has)'}", highlight=False)
    console.print(f"silhouettes  {_silhouettes_used(cap)}", highlight=False)
    console.print(f"ground truth {'gt/keypoints3d.json' if gt.is_file() else 'none'}", highlight=False)
    table = Table("camera", "image", "frames", "masks", "images", "video", "plate", "distortion", box=box.SIMPLE, pad_edge=False)
    for cam, src in zip(cap.cameras, cap.sources):
        counted = f"{src.video_frames} of {src.video_claimed}" if src.video_frames != src.video_claimed else f"{src.video_frames}"
        video = f"{src.video.name} ({counted} fr)" if src.video is not None else "-"
        plate = src.background.name if src.background is not None else "-"
        dist = f"k1 {cam.dist[0]:+.3g}" if cam.has_distortion else "none"
        table.add_row(cam.name, _fmt_size(cam.size), str(len(src.frames)), str(len(src.masks) or "-"), str(len(src.images) or "-"), video, plate, dist)
    console.print(table)
    report = cap.frame_report()
    if report:
        console.print("frame problems (only frames common to all cameras are used):")
        for line in report:
            console.print(f"  {line}", markup=False, highlight=False)
    else:
        console.print("frame problems: none")
    cap.close()
    return EXIT_OK


def cmd_synth(args, console: Console) -> int:
    try:
        with console.status("rendering"):
            write_capture(
                args.out, motion=args.motion, frames=args.frames, cameras=args.cameras, size=args.size,
                rgb=args.rgb, seed=args.seed, fps=args.fps, distortion=args.distortion,
            )  # fmt: skip
    except ValueError as exc:  # the generator's complaints about its arguments (e.g. the person leaves a view)
        raise HullposeError(str(exc)) from None
    console.print(
        f"wrote {args.out}: {args.cameras} cameras, {args.frames} frames of {args.motion}, {_fmt_size(args.size)} px"
        + (", RGB + clean plates" if args.rgb else ", masks only"),
        highlight=False,
    )
    return EXIT_OK


def _frame_volumes(args, *, skeleton: bool):
    cap = _open(args)
    options = _options(args, cap)
    _check_frame(cap, args.frame)
    rec = Reconstructor(cap, options)
    hull = rec.frame_hull(args.frame)
    return cap, hull, (rec.skeleton(hull) if skeleton else None)


def _check_suffix(path: Path, allowed: tuple[str, ...]) -> str:
    suffix = path.suffix.lower()
    if suffix not in allowed:
        raise HullposeError(f"{path}: output must end in {', '.join(allowed)}")
    return suffix


def cmd_hull(args, console: Console) -> int:
    from hullpose.io.meshes import write_obj, write_ply_mesh

    suffix = _check_suffix(args.out, (".ply", ".obj", ".npz"))
    _, hull, _ = _frame_volumes(args, skeleton=False)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".npz":
        hull.save(args.out)
        what = f"voxel volume {hull.shape[0]}x{hull.shape[1]}x{hull.shape[2]}"
    else:
        verts, faces = hull.surface_mesh()
        (write_ply_mesh if suffix == ".ply" else write_obj)(args.out, verts, faces)
        what = f"mesh of {len(verts)} vertices, {len(faces)} faces"
    console.print(f"wrote {args.out}: {what}; {hull.count} voxels of {hull.voxel_size * 1000:.1f} mm", highlight=False)
    return EXIT_OK


def cmd_skeleton(args, console: Console) -> int:
    from hullpose.io.meshes import write_ply_points

    suffix = _check_suffix(args.out, (".ply", ".npz"))
    _, hull, skel = _frame_volumes(args, skeleton=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".npz":
        skel.save(args.out)
    else:
        write_ply_points(args.out, skel.points())
    console.print(f"wrote {args.out}: {skel.count} skeleton voxels (of {hull.count} hull voxels, {hull.voxel_size * 1000:.1f} mm)", highlight=False)
    return EXIT_OK


def _sheet_tile(cap: Capture, cam: int, frame: int, strict: np.ndarray, loose: np.ndarray | None) -> np.ndarray:
    """One camera's tile of a contact sheet: its image (or, without images, its mask in grey) outlined."""
    from hullpose.io.overlay import outline_silhouette

    if cap.has_images:
        image = cap.read_image(cam, frame)
    else:
        image = np.repeat((strict.astype(np.uint8) * 160)[..., None], 3, axis=2)
    return outline_silhouette(image, strict, loose)


def cmd_masks(args, console: Console, err: Console) -> int:
    import cv2

    from hullpose.io.overlay import contact_sheet, silhouette_png

    cap = _open(args)
    frames = parse_frames(args.frames, cap.frames)
    try:
        rec = Reconstructor(cap, PipelineOptions(silhouettes=args.silhouettes))
    except ValueError as exc:
        raise HullposeError(str(exc)) from None
    talk = _chatter(console, args.quiet)
    talk.print(f"silhouettes: {SOURCE_NAMES[rec.source]}", highlight=False)
    (args.out / "sheets").mkdir(parents=True, exist_ok=True)
    for cam in cap.cameras:
        (args.out / cam.name).mkdir(exist_ok=True)
    skipped = 0
    with _progress(talk) as progress:
        task = progress.add_task("frames", total=len(frames), last="")
        for f in frames:
            try:
                sil = rec.frame_silhouettes(f)
            except MissingFrameError as exc:
                _error(err, f"frame {f} skipped: {exc}")
                skipped += 1
                continue
            loose = sil.loose or [None] * len(sil.masks)
            tiles = []
            for i, cam in enumerate(cap.cameras):
                cv2.imwrite(str(args.out / cam.name / f"{f:06d}.png"), silhouette_png(sil.masks[i], loose[i]))
                tiles.append(_sheet_tile(cap, i, f, sil.masks[i], loose[i]))
            sheet = contact_sheet(tiles, [f"{cam.name}  frame {f}" for cam in cap.cameras])
            cv2.imwrite(str(args.out / "sheets" / f"{f:06d}.jpg"), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
            progress.update(task, advance=1, last=f"frame {f}")
    cap.close()
    console.print(
        f"wrote {len(frames) - skipped} frames of {len(cap.cameras)} cameras' silhouettes to {args.out}/<cam>/ and contact sheets to {args.out / 'sheets'}",
        highlight=False, soft_wrap=True,
    )  # fmt: skip
    return EXIT_OK


def cmd_eval(args, console: Console) -> int:
    result = args.result / "keypoints3d.json" if args.result.is_dir() else args.result
    gt = args.ground_truth
    if gt.is_dir():
        gt = gt / GROUND_TRUTH if (gt / GROUND_TRUTH).exists() else gt / "keypoints3d.json"
    console.print(evaluate_files(result, gt).table(), highlight=False)
    if args.plot is not None:
        from hullpose.plots import plot_keypoint_errors

        frames, errors = keypoint_errors(result, gt)
        plot_keypoint_errors(args.plot, frames, errors, title=f"error per keypoint: {result.parent.name}/{result.name} against {gt.parent.parent.name}/{gt.parent.name}/{gt.name}")
        console.print(f"wrote {args.plot}", highlight=False, soft_wrap=True)
    return EXIT_OK


def cmd_export(args, console: Console, err: Console) -> int:
    from hullpose.export import export_result

    if not args.out.exists():
        raise HullposeError(f"{args.out}: no such result folder or file")
    path = export_result(args.out, args.format, args.output, fps=args.fps, say=lambda note: err.print(note, markup=False, highlight=False, soft_wrap=True))
    console.print(f"wrote {path}", highlight=False, soft_wrap=True)
    return EXIT_OK


def cmd_view(args, console: Console, err: Console) -> int:
    from hullpose.view import capture_of, write_viewer

    if not args.out.is_dir():
        raise HullposeError(f"{args.out}: not a result folder")
    capture = args.capture or capture_of(args.out)
    if capture is None:
        err.print("hullpose: note: no capture known (OUT/log.jsonl names none that exists; give --capture): no cameras shown", markup=False, highlight=False, soft_wrap=True)
    if args.hull and capture is None:
        raise HullposeError("--hull needs the capture: give --capture CAPTURE")
    path = write_viewer(args.output or args.out / "viewer.html", args.out, capture, hull=args.hull, grid_height=args.grid_height)
    console.print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in a browser", highlight=False, soft_wrap=True)
    return EXIT_OK


def _even_step(frames: list[int]) -> int:
    """The step between evenly spaced frames (1 otherwise), so a video of every N-th frame plays in real time."""
    steps = set(np.diff(frames).tolist())
    return steps.pop() if len(steps) == 1 and min(steps) > 0 else 1


def cmd_overlay(args, console: Console) -> int:
    from hullpose.io.keypoints import read_keypoints
    from hullpose.io.overlay import render_overlays

    result = args.out / "keypoints3d.json" if args.out.is_dir() else args.out
    frames, kp, header = read_keypoints(result)
    cap = _open(args)
    rows = {f: i for i, f in enumerate(frames)}
    available = [f for f in cap.frames if f in rows]
    if not available:
        raise HullposeError(f"{result} has no frame of the capture {args.capture}")
    chosen = parse_frames(args.frames, available)
    out_dir = args.output or (args.out if args.out.is_dir() else args.out.parent) / "overlay"
    try:
        paths = render_overlays(
            cap, out_dir, frames=chosen, keypoints=kp[[rows[f] for f in chosen]], camera=args.camera,
            video=args.video, fps=float(header.get("fps") or known_fps(cap)[0] or 30.0) / _even_step(chosen),
        )  # fmt: skip
    finally:
        cap.close()
    what = f"{paths[0]}" if len(paths) == 1 else f"{len(paths)} PNG files in {out_dir}"
    console.print(f"wrote {what}", highlight=False, soft_wrap=True)
    return EXIT_OK


# --- entry point ------------------------------------------------------------------------------------------------
def _error(err: Console, message: str) -> None:
    err.print(f"hullpose: error: {_one_line(message)}", markup=False, highlight=False, soft_wrap=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: ``sys.argv[1:]``) and return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error argparse has already printed
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    console = Console(highlight=False)
    if not console.is_terminal and "COLUMNS" not in os.environ:
        console.width = 120  # rich would wrap tables at 80 columns when writing to a file or a pipe
    err = Console(stderr=True, highlight=False)
    commands = {
        "demo": lambda: cmd_demo(args, console, err),
        "run": lambda: cmd_run(args, console, err),
        "info": lambda: cmd_info(args, console),
        "synth": lambda: cmd_synth(args, console),
        "hull": lambda: cmd_hull(args, console),
        "skeleton": lambda: cmd_skeleton(args, console),
        "eval": lambda: cmd_eval(args, console),
        "export": lambda: cmd_export(args, console, err),
        "view": lambda: cmd_view(args, console, err),
        "overlay": lambda: cmd_overlay(args, console),
        "masks": lambda: cmd_masks(args, console, err),
    }
    try:
        return commands[args.command]()
    except KeyboardInterrupt:
        _error(err, "interrupted")
        return EXIT_INTERRUPTED
    except (HullposeError, OSError) as exc:
        if args.debug:
            traceback.print_exc()
        message = str(exc) if not isinstance(exc, OSError) or not exc.filename else f"{exc.filename}: {exc.strerror}"
        _error(err, message)
        return EXIT_FRAMES_FAILED if isinstance(exc, ReconstructionError) else EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
