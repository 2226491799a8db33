"""Fuzz the loaders: damaged or random calibration files, images, masks, videos, clean plates, keypoints3d.json,
log.jsonl (read back by --resume) and voxel volumes (.npz).

The only acceptable outcomes are a successful read or a :class:`~hullpose.errors.HullposeError` (the documented
subclass for the loader); any other exception (numpy, cv2, KeyError, TypeError, ...) fails the test.
Each test starts from a valid file written by the matching writer and flips, truncates, inserts or deletes bytes,
or writes random text / bytes instead.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hullpose.errors import CalibrationError, CaptureError, HullposeError, ResumeError
from hullpose.hull.volume import Volume
from hullpose.io import calibration as cal
from hullpose.io.capture import open_capture, read_image
from hullpose.io.keypoints import KEYPOINT_NAMES, read_keypoints, write_keypoints
from hullpose.io.runlog import read_log
from hullpose.pipeline import PipelineOptions, _logged_result, run_capture
from hullpose.synthetic import ring_cameras, write_capture

#: Few examples so the file stays fast; HULLPOSE_FUZZ_EXAMPLES=1000 for a longer, random hunt. The short
#: run is derandomized, the same examples every time, so that a failure in CI can be reproduced: a damaged
#: matrix once made OpenCV abort the whole process, which leaves no report of the input behind (see
#: test_opencv_matrix_without_cols_is_a_calibration_error).
N_EXAMPLES = int(os.environ.get("HULLPOSE_FUZZ_EXAMPLES", "40"))
FUZZ = settings(
    max_examples=N_EXAMPLES,
    deadline=None,
    derandomize="HULLPOSE_FUZZ_EXAMPLES" not in os.environ,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


# --- byte mutations ----------------------------------------------------------------------------------------
@st.composite
def mutations(draw, n_max: int = 4):
    """A list of edits to apply to a file's bytes: ('flip', pos, mask), ('truncate', pos), ('insert', pos, bytes),
    ('delete', pos, n), ('replace', pos, text) with positions as fractions of the current length."""
    frac = st.floats(0.0, 1.0)
    op = st.one_of(
        st.tuples(st.just("flip"), frac, st.integers(1, 255)),
        st.tuples(st.just("truncate"), frac),
        st.tuples(st.just("insert"), frac, st.binary(min_size=1, max_size=16)),
        st.tuples(st.just("delete"), frac, st.integers(1, 64)),
        st.tuples(st.just("replace"), frac, st.sampled_from([b"nan", b"inf", b"-1e400", b"[", b"]", b"{", b"}", b'"', b"\x00",
                                                             b"0", b"-", b":", b"\n", b"abc", b"1e309", b"---", b"%YAML"])),
    )
    return draw(st.lists(op, min_size=1, max_size=n_max))


def mutate(data: bytes, ops) -> bytes:
    buf = bytearray(data)
    for op in ops:
        pos = int(op[1] * len(buf))
        if op[0] == "flip" and buf:
            pos = min(pos, len(buf) - 1)
            buf[pos] ^= op[2]
        elif op[0] == "truncate":
            del buf[pos:]
        elif op[0] == "insert":
            buf[pos:pos] = op[2]
        elif op[0] == "delete":
            del buf[pos : pos + op[2]]
        elif op[0] == "replace":
            buf[pos : pos + len(op[2])] = op[2]
    return bytes(buf)


#: A file's new contents: a mutation of the valid bytes, random bytes or random text.
def contents():
    return st.one_of(
        mutations().map(lambda ops: ("mutate", ops)),
        st.binary(max_size=256).map(lambda b: ("raw", b)),
        st.text(max_size=256).map(lambda s: ("raw", s.encode("utf-8", "surrogatepass"))),
    )


def apply(valid: bytes, content) -> bytes:
    kind, arg = content
    return mutate(valid, arg) if kind == "mutate" else arg


def expect_documented(fn, error=HullposeError):
    """Run a loader: success, or the documented error type; anything else propagates and fails the test."""
    try:
        return fn()
    except error as exc:
        assert str(exc).strip(), "errors must carry a message"
        assert "\n" not in str(exc).strip(), f"error message should be one line: {exc!r}"
        return None


# --- calibration -------------------------------------------------------------------------------------------------
CAMS = ring_cameras(3, size=(64, 48))


def _valid_calib_files() -> dict[str, dict[str, bytes]]:
    """Valid files of each format: format -> {relative path: bytes}."""
    out: dict[str, dict[str, bytes]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in cal.FORMATS:
            folder = Path(tmp) / fmt
            cal.save_calibration(cal.CameraGroup(ring_cameras(3, size=(64, 48))), folder, fmt)
            out[fmt] = {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}
    return out


VALID_CALIB = _valid_calib_files()  # a module constant rather than a fixture: hypothesis would print it on failure


def _write_tree(folder: Path, files: dict[str, bytes]) -> None:
    for rel, data in files.items():
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(data)


def _read(fmt: str, folder: Path):
    if fmt == "easymocap":
        return cal.read_easymocap(folder / "intri.yml", folder / "extri.yml")
    if fmt == "projection":
        return cal.read_projection_folder(folder / "calibration")
    if fmt == "opencv":
        return cal.read_opencv_folder(folder / "calibration")
    return cal.read_toml(folder / "calibration.toml")


def test_valid_calibrations_read(tmp_path):
    for fmt, files in VALID_CALIB.items():
        _write_tree(tmp_path / fmt, files)
        assert [c.name for c in _read(fmt, tmp_path / fmt)] == [c.name for c in CAMS]
        assert cal.load_calibration(tmp_path / fmt)[0] == fmt


@FUZZ
@given(fmt=st.sampled_from(cal.FORMATS), which=st.integers(0, 10), content=contents(), auto=st.booleans())
@example(fmt="opencv", which=0, content=("raw", b"\x00\xff\xfe garbage"), auto=False)
@example(fmt="easymocap", which=0, content=("raw", b"%YAML:1.0\n---\nnames: [a]\nK_a: 3\n"), auto=False)
@example(fmt="opencv", which=0, content=("raw", b"%YAML:1.0\n---\nCameraMatrix: [1, 2, 3, 4, 5, 6, 7, 8, 9]\n"
                                                 b"Rotation: [0,0,0]\nTranslation: [0,0,0]\nImageSize: [1e30, 5]\n"), auto=False)
@example(fmt="toml", which=0, content=("raw", b'[cam]\nmatrix = [[1,0,0],[0,1,0],[0,0,1]]\nrotation = [0,0,0]\n'
                                              b'translation = [0,0,0]\nsize = "64x48"\n'), auto=False)
@example(fmt="toml", which=0, content=("raw", b'[cam]\nmatrix = [[1,0,0],[0,1,0],[0,0,1]]\nrotation = [[0,0,0]]\n'
                                              b'translation = [0,0,0]\n'), auto=False)
@example(fmt="toml", which=0, content=("raw", b'[cam]\nmatrix = [[1,0,0],[0,1,0],[0,0,1]]\nrotation = [0,0,0]\n'
                                              b'translation = [0,0,0]\nsize = [inf, 48]\n'), auto=False)
@example(fmt="toml", which=0, content=("raw", b'[cam]\nmatrix = [[1,0,0],[0,1,0],[0,0,1]]\nrotation = [0,0,0]\n'
                                              b'translation = [0,0,1' + b"0" * 400 + b']\n'), auto=False)
@example(fmt="opencv", which=0, content=("raw", b"%YAML:1.0\n---\nCameraMatrix: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
                                                 b"Rotation: [0,0,0]\nTranslation: [0,0,0]\nImageSize: [.inf, 5]\n"), auto=False)
@example(fmt="easymocap", which=0, content=("raw", b"%YAML:1.0\n---\nnames: [a]\nK_a: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
                                                    b"H_a: .inf\nW_a: .nan\n"), auto=False)
def test_fuzz_calibration(fmt, which, content, auto):
    files = dict(VALID_CALIB[fmt])
    rel = sorted(files)[which % len(files)]
    files[rel] = apply(files[rel], content)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        _write_tree(folder, files)
        if auto:
            expect_documented(lambda: cal.load_calibration(folder), CalibrationError)
        else:
            expect_documented(lambda: _read(fmt, folder), CalibrationError)


@FUZZ
@given(content=contents())
@example(content=("raw", b"\x00" * 64))
@example(content=("raw", b"-"))  # a top-level YAML list: getNode() asserted in OpenCV (cv2.error)
def test_fuzz_opencv_camera(content):
    rel = sorted(VALID_CALIB["opencv"])[0]
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".yml", ".xml", ".json"):
            path = Path(tmp) / f"cam{suffix}"
            path.write_bytes(apply(VALID_CALIB["opencv"][rel], content))
            expect_documented(lambda: cal.read_opencv_camera(path), CalibrationError)


def test_opencv_garbage_is_a_calibration_error(tmp_path):
    """Binary garbage in a FileStorage file: a CalibrationError naming the file, not a cv2.error."""
    path = tmp_path / "cam.yml"
    path.write_bytes(b"\x00\xff\xfe garbage")
    with pytest.raises(CalibrationError, match="cam.yml"):
        cal.read_opencv_camera(path)


# --- images and masks --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def capture_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("fuzz_capture") / "cap"
    write_capture(root, frames=2, cameras=3, size=(64, 48), rgb=True)
    return root


@FUZZ
@given(kind=st.sampled_from(["images", "mask"]), frame=st.integers(0, 1), content=contents())
@example(kind="images", frame=1, content=("mutate", [("truncate", 0.5)]))
@example(kind="mask", frame=1, content=("raw", b""))
def test_fuzz_images_and_masks(capture_dir, kind, frame, content):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "cap"
        shutil.copytree(capture_dir, root)
        path = sorted((root / kind / "02").iterdir())[frame]
        path.write_bytes(apply(path.read_bytes(), content))
        expect_documented(lambda: read_image(path, grey=kind == "mask"), CaptureError)
        cap = expect_documented(lambda: open_capture(root), CaptureError)
        if cap is None:
            return
        if kind == "mask":
            m = expect_documented(lambda: cap.read_mask(1, frame), CaptureError)
            assert m is None or (m.dtype == bool and m.shape == (48, 64))
        else:
            img = expect_documented(lambda: cap.read_image(1, frame), CaptureError)
            assert img is None or (img.dtype == np.uint8 and img.shape == (48, 64, 3))
        expect_documented(lambda: list(cap.iter_frames(images=True)), CaptureError)
        cap.close()


def test_truncated_image_is_a_capture_error(capture_dir, tmp_path):
    root = tmp_path / "cap"
    shutil.copytree(capture_dir, root)
    path = root / "mask" / "02" / "000001.png"
    path.write_bytes(path.read_bytes()[:20])
    cap = open_capture(root)
    with pytest.raises(CaptureError, match="000001.png"):
        cap.read_mask(1, 1)


# --- videos --------------------------------------------------------------------------------------------------------
def _write_video(path: Path, fourcc: str, frames: int = 6, size=(64, 48)) -> None:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10.0, size)
    assert vw.isOpened(), f"cannot write {fourcc} video"
    rng = np.random.default_rng(0)
    for _ in range(frames):
        vw.write(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    vw.release()


@pytest.fixture(scope="module")
def video_capture(tmp_path_factory, capture_dir) -> dict[str, Path]:
    """Video captures (images replaced by one video per camera), keyed by container suffix."""
    out = {}
    for suffix, fourcc in ((".avi", "MJPG"), (".mp4", "mp4v")):
        root = tmp_path_factory.mktemp("fuzz_video" + suffix.strip(".")) / "cap"
        shutil.copytree(capture_dir, root, ignore=shutil.ignore_patterns("images", "mask"))
        (root / "videos").mkdir()
        for cam in ("01", "02", "03"):
            _write_video(root / "videos" / f"{cam}{suffix}", fourcc)
        out[suffix] = root
    return out


@settings(FUZZ, max_examples=max(1, N_EXAMPLES * 3 // 4))
@given(suffix=st.sampled_from([".avi", ".mp4"]), content=contents(), frame=st.integers(0, 8))
@example(suffix=".avi", content=("mutate", [("truncate", 0.5)]), frame=5)
@example(suffix=".mp4", content=("mutate", [("truncate", 0.5)]), frame=5)
@example(suffix=".mp4", content=("raw", b""), frame=0)
def test_fuzz_videos(video_capture, suffix, content, frame):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "cap"
        shutil.copytree(video_capture[suffix], root)
        path = root / "videos" / f"02{suffix}"
        path.write_bytes(apply(path.read_bytes(), content))
        cap = expect_documented(lambda: open_capture(root), CaptureError)
        if cap is None:
            return
        img = expect_documented(lambda: cap.read_image(1, frame), CaptureError)
        assert img is None or (img.dtype == np.uint8 and img.shape == (48, 64, 3))
        expect_documented(lambda: [cap.read_image(1, f) for f in cap.frames], CaptureError)
        cap.close()


# --- keypoints3d.json --------------------------------------------------------------------------------------------
def _valid_keypoints_doc() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "keypoints3d.json"
        kp = np.random.default_rng(0).normal(size=(3, 18, 4))
        kp[..., 3] = 0.9
        kp[1, 4, 3] = 0.0
        write_keypoints(path, [0, 1, 2], kp)
        return json.loads(path.read_text())


VALID_KP = _valid_keypoints_doc()

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=6),
    max_leaves=30,
)


@st.composite
def keypoint_docs(draw):
    """A valid document with a few of its values (found by a random path) replaced, deleted or resized."""
    doc = json.loads(json.dumps(VALID_KP))
    for _ in range(draw(st.integers(1, 4))):
        parent, key = None, None
        node = doc
        depth = draw(st.integers(0, 5))
        for _ in range(depth):
            if isinstance(node, dict) and node:
                k = draw(st.sampled_from(sorted(node)))
            elif isinstance(node, list) and node:
                k = draw(st.integers(0, len(node) - 1))
            else:
                break
            parent, key, node = node, k, node[k]
        action = draw(st.sampled_from(["replace", "delete", "grow", "shrink", "stringify"]))
        if parent is None:
            if action == "replace":
                doc = draw(json_values)
            continue
        if action == "replace":
            parent[key] = draw(json_values)
        elif action == "delete":
            del parent[key]
        elif action == "grow" and isinstance(node, list):
            node.extend([draw(json_values)] * draw(st.integers(1, 40)))
        elif action == "shrink" and isinstance(node, list):
            del node[draw(st.integers(0, len(node))) :]
        elif action == "stringify":
            parent[key] = json.dumps(node) if not isinstance(node, str) else node
    return doc


@FUZZ
@given(doc=st.one_of(keypoint_docs(), json_values))
@example(doc={"keypoints": list(KEYPOINT_NAMES), "frames": [{"frame": 0}]})
@example(doc={"keypoints": list(KEYPOINT_NAMES), "frames": [{"frame": "a", "keypoints3d": [[0, 0, 0, 1]] * 18}]})
@example(doc={"keypoints": list(KEYPOINT_NAMES), "frames": [{"frame": 0, "keypoints3d": [[0, "x", 0, 1]] * 18}]})
@example(doc={"keypoints": list(KEYPOINT_NAMES), "frames": [{"frame": 0, "keypoints3d": [[0, 0]] * 18}]})
@example(doc={"keypoints": list(KEYPOINT_NAMES), "frames": [{"frame": 0, "keypoints3d": [5] * 18}]})
@example(doc={"keypoints": list(KEYPOINT_NAMES), "frames": 3})
@example(doc={"keypoints": 3})
@example(doc=[1, 2])
def test_fuzz_keypoints_json(doc):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "keypoints3d.json"
        path.write_text(json.dumps(doc))  # NaN / Infinity are written as JSON's common extension
        out = expect_documented(lambda: read_keypoints(path))
        if out is not None:
            frames, kp, header = out
            assert kp.shape == (len(frames), 18, 4) and kp.dtype == float
            assert all(isinstance(f, int) for f in frames)


@FUZZ
@given(content=contents())
@example(content=("raw", b"\xff\xfe\x00"))
def test_fuzz_keypoints_bytes(content):
    valid = json.dumps(VALID_KP).encode()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "keypoints3d.json"
        path.write_bytes(apply(valid, content))
        expect_documented(lambda: read_keypoints(path))


def test_valid_keypoints_read(tmp_path):
    path = tmp_path / "keypoints3d.json"
    path.write_text(json.dumps(VALID_KP))
    frames, kp, header = read_keypoints(path)
    assert frames == [0, 1, 2] and kp.shape == (3, 18, 4) and np.isnan(kp[1, 4, 0]) and kp[1, 4, 3] == 0


@pytest.mark.parametrize("value", [b".inf", b".nan", b"-3", b"abc"])
def test_easymocap_bad_image_size_is_a_calibration_error(tmp_path, value):
    """H_/W_ that are not positive finite numbers: a CalibrationError (int(inf) used to raise OverflowError)."""
    good = tmp_path / "good"
    _write_tree(good, VALID_CALIB["easymocap"])
    intri = good / "intri.yml"
    intri.write_bytes(intri.read_bytes().replace(b"W_01: 64", b"W_01: " + value))
    with pytest.raises(CalibrationError, match="intri.yml"):
        cal.read_easymocap(intri, good / "extri.yml")


def test_truncated_videos_are_capture_errors(video_capture, tmp_path):
    """A half-written MJPG .avi opens and fails on its missing frames; an .mp4 without its index fails to open."""
    for suffix in (".avi", ".mp4"):
        root = tmp_path / suffix.strip(".")
        shutil.copytree(video_capture[suffix], root)
        path = root / "videos" / f"02{suffix}"
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
        with pytest.raises(CaptureError, match=f"02{suffix}"):
            cap = open_capture(root)
            for f in cap.frames:
                cap.read_image(1, f)


@pytest.mark.parametrize("suffix", [".yml", ".xml"])
def test_opencv_matrix_without_cols_is_a_calibration_error(tmp_path, suffix):
    """A damaged !!opencv-matrix (no ``cols``) made OpenCV corrupt its heap and abort the process; it is
    refused before OpenCV reads it. (The fuzzing found it in a YAML file named .xml.)"""
    valid = VALID_CALIB["opencv"][sorted(VALID_CALIB["opencv"])[0]]
    assert b"cols:" in valid
    path = tmp_path / f"cam{suffix}"
    path.write_bytes(valid.replace(b"cols:", b"\x93ols:", 1))
    with pytest.raises(CalibrationError, match="opencv-matrix"):
        cal.read_opencv_camera(path)


# --- clean plates ------------------------------------------------------------------------------------------------
@FUZZ
@given(video=st.booleans(), content=contents())
@example(video=False, content=("mutate", [("truncate", 0.3)]))
@example(video=True, content=("mutate", [("truncate", 0.5)]))
def test_fuzz_clean_plates(capture_dir, video, content):
    """A damaged clean plate (an image, or a video of the empty scene): a CaptureError when it is read."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "cap"
        shutil.copytree(capture_dir, root)
        plate = next((root / "background").glob("02.*"))
        if video:
            plate.unlink()
            plate = root / "background" / "02.avi"
            _write_video(plate, "MJPG")
        plate.write_bytes(apply(plate.read_bytes(), content))
        cap = expect_documented(lambda: open_capture(root), CaptureError)
        if cap is None:
            return
        img = expect_documented(lambda: cap.read_background(1), CaptureError)
        assert img is None or (img.dtype == np.uint8 and img.shape == (48, 64, 3))
        cap.close()


# --- log.jsonl, read back by --resume ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_log(tmp_path_factory, capture_dir) -> bytes:
    """The log.jsonl of a real 2-frame run of the fuzzing capture."""
    out = tmp_path_factory.mktemp("fuzz_log")
    run_capture(open_capture(capture_dir), out, options=PipelineOptions(grid_height=32))
    return (out / "log.jsonl").read_bytes()


@FUZZ
@given(content=contents())
@example(content=("raw", b"\xff\xfe\n"))  # not UTF-8: was a UnicodeDecodeError
@example(content=("raw", b'{"run": {}}\n{"frame": 0}\n'))  # a record without its fields: was a KeyError
@example(content=("raw", b'{"run": {}}\n{"frame": 0, "status": "ok", "keypoints": [[1, 2]]}\n'))
def test_fuzz_run_log(run_log, content):
    """A damaged log.jsonl: read_log and the resumed records give results or a ResumeError naming the file."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.jsonl"
        path.write_bytes(apply(run_log, content))
        out = expect_documented(lambda: read_log(path), ResumeError)
        if out is None:
            return
        header, records, end = out
        assert header is None or isinstance(header, dict)
        assert 0 <= end <= path.stat().st_size
        for record in records:
            res = expect_documented(lambda: _logged_result(path, record), ResumeError)
            assert res is None or res.keypoints is None or res.keypoints.shape == (18, 4)


def test_valid_run_log_reads(run_log, tmp_path):
    path = tmp_path / "log.jsonl"
    path.write_bytes(run_log)
    header, records, end = read_log(path)
    assert header["options"]["grid_height"] == 32
    assert end == len(run_log) - len(run_log.splitlines(keepends=True)[-1])  # up to the tracking record
    assert [_logged_result(path, r).frame for r in records] == [0, 1]


# --- voxel volumes (.npz of hullpose hull / skeleton) --------------------------------------------------------------
def _valid_volume() -> bytes:
    occ = np.zeros((5, 6, 7), bool)
    occ[1:4, 2:5, 3:6] = True
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "v.npz"
        Volume(occ, [0.1, -0.2, 0.0], 0.01).save(path)
        return path.read_bytes()


VALID_VOLUME = _valid_volume()


@FUZZ
@given(content=contents())
@example(content=("mutate", [("truncate", 0.5)]))
@example(content=("mutate", [("flip", 0.5, 1)]))  # a corrupt deflate stream: was a zlib.error
@example(content=("mutate", [("flip", 0.84375, 1)]))  # an unknown compression method: was a NotImplementedError
@example(content=("mutate", [("flip", 0.8385528652821672, 64)]))  # zip version 10.9: was a NotImplementedError
def test_fuzz_volume_npz(content):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "v.npz"
        path.write_bytes(apply(VALID_VOLUME, content))
        vol = expect_documented(lambda: Volume.load(path))
        assert vol is None or vol.occupancy.ndim == 3


def test_valid_volume_reads(tmp_path):
    path = tmp_path / "v.npz"
    path.write_bytes(VALID_VOLUME)
    vol = Volume.load(path)
    assert vol.shape == (5, 6, 7) and vol.count == 27 and vol.voxel_size == 0.01
