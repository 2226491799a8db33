"""The ``hullpose`` command line and the PLY/OBJ writers, on a tiny synthetic capture (4 cameras, 160x120, 3 frames)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hullpose import cli
from hullpose.cli import EXIT_FRAMES_FAILED, EXIT_OK, EXIT_USAGE, PER_FRAME_NOTE, exit_code, main
from hullpose.io.meshes import write_obj, write_ply_mesh, write_ply_points
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.pipeline import FrameResult

GRID = ["--grid-height", "64"]
SUBCOMMANDS = ("demo", "run", "info", "synth", "hull", "skeleton")


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    """A tiny capture written through the CLI itself (``hullpose synth``)."""
    root = tmp_path_factory.mktemp("cli") / "tiny"
    rc = main(["synth", str(root), "--cameras", "4", "--size", "160x120", "--frames", "3", "--seed", "1"])
    assert rc == EXIT_OK
    return root


def error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.strip()]


def read_ply(path: Path) -> dict[str, np.ndarray]:
    """A small independent PLY reader (ascii and binary_little_endian; float vertices, uchar/int face lists)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply"
    fmt = header[1].split()[1]
    elements: list[tuple[str, int, list[list[str]]]] = []
    for line in header[2:]:
        words = line.split()
        if words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            elements[-1][2].append(words[1:])
    out: dict[str, np.ndarray] = {}
    body = data[end:]
    if fmt == "ascii":
        rows = iter(body.decode("ascii").splitlines())
        for name, count, props in elements:
            width = -1 if props[0][0] == "list" else len(props)
            out[name] = np.array([[float(v) for v in next(rows).split()] for _ in range(count)]).reshape(count, width)
        assert next(rows, None) is None, "trailing data after the last element"
        if "face" in out:
            out["face"] = out["face"][:, 1:].astype(int)
        return out
    assert fmt == "binary_little_endian"
    pos = 0
    for name, count, props in elements:
        if props[0][0] == "list":
            assert props[0][1:3] == ["uchar", "int"]
            faces = []
            for _ in range(count):
                k = body[pos]
                faces.append(np.frombuffer(body, "<i4", k, pos + 1))
                pos += 1 + 4 * k
            out[name] = np.array(faces).reshape(count, -1)
        else:
            assert all(p == ["float", axis] for p, axis in zip(props, "xyz"))
            out[name] = np.frombuffer(body, "<f4", count * len(props), pos).reshape(count, len(props))
            pos += 4 * count * len(props)
    assert pos == len(body), "file size does not match the header"
    return out


# --- help, version, usage --------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ("",) + SUBCOMMANDS)
def test_help_of_every_command(command, capsys):
    argv = [command, "--help"] if command else ["--help"]
    assert main(argv) == EXIT_OK
    out = capsys.readouterr().out
    assert "usage: hullpose" in out
    assert "exit codes:" in out
    if command in ("run", "hull", "skeleton"):
        assert f"(default: {cli.DEFAULT_GRID_HEIGHT} voxels)" in out
        assert "(default: auto)" in out


def test_help_defaults_come_from_the_library(capsys):
    main(["synth", "--help"])
    out = capsys.readouterr().out
    d = cli.SYNTH_DEFAULTS
    assert f"(default: {d['size'][0]}x{d['size'][1]})" in out
    assert f"number of frames (default: {d['frames']})" in out


def test_version(capsys):
    assert main(["--version"]) == EXIT_OK
    assert capsys.readouterr().out.strip() == f"hullpose {cli.hullpose.__version__}"


def test_bad_option_is_usage_error(capsys):
    assert main(["run", "x", "-o", "y", "--thinning", "nope"]) == EXIT_USAGE
    assert main([]) == EXIT_USAGE


# --- synth + info ------------------------------------------------------------------------------------------------
def test_synth_info_round_trip(capture, capsys):
    assert (capture / "intri.yml").is_file() and (capture / "gt" / "keypoints3d.json").is_file()
    assert main(["info", str(capture)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "easymocap, 4 cameras" in out
    assert "3 common to all cameras (0..2)" in out
    assert "masks, images, clean plates" in out
    assert "fps          30" in out
    for name in ("01", "02", "03", "04"):
        assert any(line.split()[:3] == [name, "160x120", "3"] for line in out.splitlines() if line.strip())
    assert "frame problems: none" in out


def test_info_reports_missing_frames(capture, tmp_path, capsys):
    cap = tmp_path / "cap"
    shutil.copytree(capture, cap)
    (cap / "mask" / "02" / "000001.png").unlink()
    (cap / "images" / "02" / "000001.jpg").unlink()
    assert main(["info", str(cap)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "2 common to all cameras" in out
    assert "camera 02: 1 frame(s) missing (1)" in out
    assert main(["run", str(cap), "-o", str(tmp_path / "res"), *GRID, "--no-track"]) == EXIT_OK
    assert "hullpose: warning: camera 02: 1 frame(s) missing (1)" in capsys.readouterr().err  # run says so too


def test_a_camera_without_data_is_left_out_with_a_warning(capture, tmp_path, capsys):
    cap = tmp_path / "cap"
    shutil.copytree(capture, cap)
    shutil.rmtree(cap / "mask" / "02")
    shutil.rmtree(cap / "images" / "02")
    out = tmp_path / "res"
    assert main(["run", str(cap), "-o", str(out), *GRID, "--no-track"]) == EXIT_OK
    err = capsys.readouterr().err
    assert "hullpose: warning: camera 02 left out (" in err and "has no frames" in err and "using the 3 others" in err
    header = json.loads((out / "log.jsonl").read_text().splitlines()[0])["run"]
    assert header["cameras_left_out"] == ["02"]
    assert len(_frame_records(out)) == 3
    # a resumed run must leave out the same cameras
    assert main(["run", str(cap), "-o", str(out), *GRID, "--no-track", "--resume", "--exclude-cameras", "02,03"]) == EXIT_USAGE
    assert "cameras_left_out: ['02'] -> ['02', '03']" in capsys.readouterr().err


def test_excluded_cameras_are_named_by_info_and_kept_out_of_the_run(capture, tmp_path, capsys):
    assert main(["info", str(capture), "--exclude-cameras", "03"]) == EXIT_OK
    shown = capsys.readouterr()
    assert "3 cameras" in shown.out and "left out     camera 03: excluded" in shown.out and shown.err == ""
    out = tmp_path / "res"
    assert main(["run", str(capture), "-o", str(out), *GRID, "--no-track", "--exclude-cameras", "03"]) == EXIT_OK
    assert "warning" not in capsys.readouterr().err  # the user asked for it
    assert json.loads((out / "log.jsonl").read_text().splitlines()[0])["run"]["cameras_left_out"] == ["03"]
    assert main(["run", str(capture), "-o", str(tmp_path / "x"), "--exclude-cameras", "07"]) == EXIT_USAGE
    assert error_lines(capsys.readouterr().err) == ["hullpose: error: cannot exclude camera(s) 07: the calibration has 01, 02, 03, 04"]


# --- errors: one line, no traceback, exit 2 ----------------------------------------------------------------------
def test_bad_capture_path(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope")]) == EXIT_USAGE
    err = capsys.readouterr().err
    lines = error_lines(err)
    assert len(lines) == 1 and lines[0].startswith("hullpose: error: ") and "nope" in lines[0]
    assert "Traceback" not in err


BROKEN_INTRI = {
    # unparsable YAML (OpenCV 5 raises SystemError from cv2.FileStorage here, not cv2.error)
    "syntax": "%YAML:1.0\nnames: [01, 02\nK_01: !!opencv-matrix {rows: 3\n",
    # parses, but camera 01's intrinsic matrix is 2x2
    "shape": '%YAML:1.0\nnames: ["01", "02", "03", "04"]\nK_01: !!opencv-matrix\n  rows: 2\n  cols: 2\n  dt: d\n  data: [1, 0, 0, 1]\n',
}


@pytest.mark.parametrize("kind", sorted(BROKEN_INTRI))
def test_broken_calibration(capture, tmp_path, capsys, kind):
    cap = tmp_path / "broken"
    shutil.copytree(capture, cap)
    (cap / "intri.yml").write_text(BROKEN_INTRI[kind])
    for argv in (["info", str(cap)], ["run", str(cap), "-o", str(tmp_path / "out"), *GRID]):
        assert main(argv) == EXIT_USAGE
        err = capsys.readouterr().err
        lines = error_lines(err)
        assert len(lines) == 1 and lines[0].startswith("hullpose: error: ") and "intri.yml" in lines[0], err
        assert "Traceback" not in err


def test_debug_shows_traceback(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope"), "--debug"]) == EXIT_USAGE
    assert "Traceback" in capsys.readouterr().err


def test_min_views_out_of_range(capture, tmp_path, capsys):
    assert main(["run", str(capture), "-o", str(tmp_path / "o"), "--min-views", "9", *GRID]) == EXIT_USAGE
    assert "--min-views" in capsys.readouterr().err


# --- hull and skeleton -------------------------------------------------------------------------------------------
def test_hull_writes_a_ply_mesh(capture, tmp_path):
    out = tmp_path / "hull.ply"
    assert main(["hull", str(capture), "--frame", "1", "-o", str(out), *GRID]) == EXIT_OK
    ply = read_ply(out)
    verts, faces = ply["vertex"], ply["face"]
    assert len(verts) > 0 and faces.shape[1] == 3 and len(faces) > 0
    assert faces.min() >= 0 and faces.max() < len(verts)
    # a person standing on the floor of a metric, +z-up world
    assert -0.1 < verts[:, 2].min() < 0.3 and 1.4 < verts[:, 2].max() < 2.2


def test_hull_obj_and_npz(capture, tmp_path):
    from hullpose.hull.volume import Volume

    assert main(["hull", str(capture), "--frame", "0", "-o", str(tmp_path / "h.obj"), *GRID]) == EXIT_OK
    lines = (tmp_path / "h.obj").read_text().splitlines()
    assert any(line.startswith("v ") for line in lines) and any(line.startswith("f ") for line in lines)
    assert main(["hull", str(capture), "--frame", "0", "-o", str(tmp_path / "h.npz"), *GRID]) == EXIT_OK
    vol = Volume.load(tmp_path / "h.npz")
    assert vol.count > 0 and max(vol.shape) <= 64 + 4


def test_hull_bad_frame_and_suffix(capture, tmp_path, capsys):
    assert main(["hull", str(capture), "--frame", "7", "-o", str(tmp_path / "h.ply"), *GRID]) == EXIT_USAGE
    assert main(["hull", str(capture), "--frame", "0", "-o", str(tmp_path / "h.stl"), *GRID]) == EXIT_USAGE
    assert len(error_lines(capsys.readouterr().err)) == 2


def test_skeleton_writes_points(capture, tmp_path):
    out = tmp_path / "skel.ply"
    assert main(["skeleton", str(capture), "--frame", "2", "-o", str(out), *GRID]) == EXIT_OK
    pts = read_ply(out)["vertex"]
    assert pts.shape[1] == 3 and 0 < len(pts) < 2000


# --- run ------------------------------------------------------------------------------------------------------------
def _frame_records(out) -> list[dict]:
    """``log.jsonl``'s frame records (its first line is the run header)."""
    records = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert "run" in records[0] and "frame" not in records[0]
    return [r for r in records[1:] if "tracking" not in r]


def test_run_writes_log_and_keypoints(capture, tmp_path, capsys):
    out = tmp_path / "res"
    rc = main(["run", str(capture), "-o", str(out), *GRID])
    log = _frame_records(out)
    assert [r["frame"] for r in log] == [0, 1, 2]
    assert all({"frame", "stage", "status", "reason", "timings_ms"} <= set(r) for r in log)
    assert rc in (EXIT_OK, EXIT_FRAMES_FAILED)
    doc = json.loads((out / "keypoints3d.json").read_text())
    assert doc["keypoints"] == list(KEYPOINT_NAMES)
    assert [f["frame"] for f in doc["frames"]] == [0, 1, 2]
    assert doc["fps"] == 30.0 and doc["units"] == "m" and doc["up"] == "+z"
    captured = capsys.readouterr()
    assert "frames: 3" in captured.out


@pytest.mark.parametrize("track", [True, False])
def test_run_tracks_unless_asked_not_to(capture, tmp_path, capsys, track):
    out = tmp_path / "res"
    assert main(["run", str(capture), "-o", str(out), *GRID, *([] if track else ["--no-track"])]) == EXIT_OK
    captured = capsys.readouterr()
    assert captured.out.count(PER_FRAME_NOTE) == (0 if track else 1), captured.out
    assert captured.out.count("tracked: one skeleton over 3 frames") == (1 if track else 0), captured.out
    assert PER_FRAME_NOTE not in captured.err and error_lines(captured.err) == []
    text = captured.out.replace(str(tmp_path), "<tmp>").lower()
    for word in ("not implemented", "warning", "error", "missing"):
        assert word not in text, (word, captured.out)
    log = _frame_records(out)
    assert len(log) == 3 and all(r["status"] in ("ok", "partial") and r["stage"] == "done" for r in log)
    assert all("missing_stage" not in r for r in log)
    last = json.loads((out / "log.jsonl").read_text().splitlines()[-1])
    assert ("tracking" in last) == track
    assert (out / "skeleton.json").is_file() == track
    doc = json.loads((out / "keypoints3d.json").read_text())
    assert [f["frame"] for f in doc["frames"]] == [0, 1, 2] and all(f["keypoints3d"] for f in doc["frames"])
    per_frame = np.array([r["keypoints"] for r in log], dtype=float)
    written = np.array([f["keypoints3d"] for f in doc["frames"]], dtype=float)
    assert np.allclose(written, per_frame, atol=1e-6) != track  # tracking moves the keypoints onto one skeleton


def test_run_online_tracks_each_frame_as_it_comes(capture, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", str(capture), "-o", str(out), *GRID, "--online", "--lag", "0"]) == EXIT_OK
    captured = capsys.readouterr()
    assert "tracked online (each frame's pose 0 s later): one skeleton over 3 frames" in captured.out, captured.out
    last = json.loads((out / "log.jsonl").read_text().splitlines()[-1])
    assert last["tracking"]["online"] == {"lag_s": 0.0} and last["tracking"]["frames"] == 3
    skeleton = json.loads((out / "skeleton.json").read_text())
    assert [f["frame"] for f in skeleton["frames"]] == [0, 1, 2]
    doc = json.loads((out / "keypoints3d.json").read_text())
    assert [f["frame"] for f in doc["frames"]] == [0, 1, 2] and all(f["keypoints3d"] for f in doc["frames"])


@pytest.mark.parametrize(
    "args, message",
    [(["--lag", "0.2"], "--lag needs --online"), (["--online", "--no-track"], "exclude each other"), (["--online", "--lag", "0.6"], "--lag must be under 0.5 s")],
)
def test_online_options_that_do_not_fit_are_refused(capture, tmp_path, capsys, args, message):
    assert main(["run", str(capture), "-o", str(tmp_path / "res"), *GRID, *args]) == EXIT_USAGE
    assert message in capsys.readouterr().err


def test_run_holds_the_bones_of_an_earlier_run(capture, tmp_path, capsys):
    first = tmp_path / "first"
    assert main(["run", str(capture), "-o", str(first), *GRID]) == EXIT_OK
    bones = [j["length"] for j in json.loads((first / "skeleton.json").read_text())["joints"]]
    longer = json.loads((first / "skeleton.json").read_text())
    for joint in longer["joints"]:  # another take's bones: 5 % longer
        joint["length"] *= 1.05
        joint["offset"] = [1.05 * v for v in joint["offset"]]
    (tmp_path / "calibration.json").write_text(json.dumps(longer))
    for extra in ([], ["--online"]):
        out = tmp_path / ("online" if extra else "offline")
        assert main(["run", str(capture), "-o", str(out), *GRID, "--bones", str(tmp_path / "calibration.json"), *extra]) == EXIT_OK
        held = [j["length"] for j in json.loads((out / "skeleton.json").read_text())["joints"]]
        np.testing.assert_allclose(held, 1.05 * np.array(bones), rtol=1e-6)
        assert json.loads((out / "log.jsonl").read_text().splitlines()[-1])["tracking"]["bones"] == "given"
        assert "one skeleton over 3 frames, bones given;" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--units", "mm"], "its bones are in 'm', this run's units are 'mm'"),
        (["--no-track"], "--bones and --no-track exclude each other"),
    ],
)
def test_bones_that_do_not_fit_are_refused(capture, tmp_path, capsys, args, message):
    first = tmp_path / "first"
    assert main(["run", str(capture), "-o", str(first), *GRID]) == EXIT_OK
    assert main(["run", str(capture), "-o", str(tmp_path / "res"), *GRID, "--bones", str(first / "skeleton.json"), *args]) == EXIT_USAGE
    assert message in capsys.readouterr().err
    assert main(["run", str(capture), "-o", str(tmp_path / "res"), *GRID, "--bones", str(first / "keypoints3d.json")]) == EXIT_USAGE
    assert "not a hullpose skeleton file" in capsys.readouterr().err
    broken = json.loads((first / "skeleton.json").read_text())
    knee = next(j for j in broken["joints"] if j["name"] == "left_knee")
    knee["length"], knee["offset"] = 0.0, [0.0, 0.0, 0.0]
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    assert main(["run", str(capture), "-o", str(tmp_path / "res"), *GRID, "--bones", str(tmp_path / "broken.json")]) == EXIT_USAGE
    assert "broken.json: bone lengths must be positive: left_knee" in capsys.readouterr().err


def test_a_single_frame_keeps_its_per_frame_keypoints(capture, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", str(capture), "-o", str(out), "--frames", "1", *GRID]) == EXIT_OK
    assert "not tracked, keypoints are per frame: fewer than 2 frames" in capsys.readouterr().out
    doc = json.loads((out / "keypoints3d.json").read_text())
    assert np.array(doc["frames"][0]["keypoints3d"], dtype=float)[:, 3].min() > 0
    assert np.allclose(np.array(doc["frames"][0]["keypoints3d"], dtype=float), np.array(_frame_records(out)[0]["keypoints"]), atol=1e-6)
    assert not (out / "skeleton.json").exists()


def test_no_track_removes_a_stale_skeleton(capture, tmp_path):
    out = tmp_path / "res"
    assert main(["run", str(capture), "-o", str(out), *GRID]) == EXIT_OK
    assert (out / "skeleton.json").is_file()
    assert main(["run", str(capture), "-o", str(out), "--no-track", *GRID]) == EXIT_OK
    assert not (out / "skeleton.json").exists()


@pytest.mark.parametrize("spec, frames", [("1:3", [1, 2]), ("0:3:2", [0, 2]), ("2", [2]), (":2", [0, 1])])
def test_run_frame_selection(capture, tmp_path, spec, frames):
    out = tmp_path / "res"
    main(["run", str(capture), "-o", str(out), "--frames", spec, "--no-track", *GRID])
    log = _frame_records(out)
    assert [r["frame"] for r in log] == frames


@pytest.mark.parametrize("spec", ["5:9", "a:b", "1:2:3:4"])
def test_run_bad_frame_selection(capture, tmp_path, spec, capsys):
    assert main(["run", str(capture), "-o", str(tmp_path / "o"), "--frames", spec, *GRID]) == EXIT_USAGE
    assert len(error_lines(capsys.readouterr().err)) == 1


def test_demo(tmp_path, capsys):
    rc = main(["demo", str(tmp_path / "demo"), *GRID])
    out = capsys.readouterr().out
    assert rc in (EXIT_OK, EXIT_FRAMES_FAILED)
    assert "frames: 20" in out and PER_FRAME_NOTE not in out and "tracked: one skeleton over 20 frames" in out
    text = out.replace(str(tmp_path), "<tmp>")
    assert "not implemented" not in text and "missing" not in text and "stage '" not in text
    assert re.search(r"^MPJPE \d+\.\d mm, PCK@50mm ", out, re.M), out  # evaluated, not "not available"
    assert (tmp_path / "demo" / "capture" / "gt" / "keypoints3d.json").is_file()
    assert len(_frame_records(tmp_path / "demo" / "result")) == 20
    viewer, overlay = tmp_path / "demo" / "result" / "viewer.html", tmp_path / "demo" / "result" / "overlay" / "frame_000010.png"
    assert viewer.stat().st_size > 10_000 and overlay.stat().st_size > 10_000
    assert f"viewer: {viewer}" in out and f"overlay: {overlay}" in out


def test_exit_codes():
    ok = FrameResult(0, "ok", stage="done")
    partial = FrameResult(1, "partial", stage="done")
    bad = FrameResult(2, "failed", "the visual hull is empty", "hull")
    assert exit_code([ok, partial]) == EXIT_OK
    assert exit_code([]) == EXIT_OK
    assert exit_code([ok, bad]) == EXIT_FRAMES_FAILED
    assert exit_code([bad]) == EXIT_FRAMES_FAILED
    assert exit_code([bad, bad]) == EXIT_FRAMES_FAILED


def test_help_has_no_exit_code_3(capsys):
    assert main(["run", "--help"]) == EXIT_OK
    out = capsys.readouterr().out
    assert not any(line.split()[:1] == ["3"] for line in out.splitlines()), out
    assert "not implemented" not in out


# --- the real console script ---------------------------------------------------------------------------------
def test_console_script(tmp_path):
    script = Path(sys.executable).with_name("hullpose")
    assert script.exists(), f"no console script next to {sys.executable}: install the package (pip install -e .)"
    proc = subprocess.run([str(script), "info", str(tmp_path / "missing")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == EXIT_USAGE
    assert error_lines(proc.stderr) == [f"hullpose: error: {tmp_path / 'missing'}: not a folder"]
    assert proc.stdout == ""


# --- exports -------------------------------------------------------------------------------------------------------
TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.5]], float)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.mark.parametrize("binary", [True, False])
def test_ply_mesh_round_trip(tmp_path, binary):
    ply = read_ply(write_ply_mesh(tmp_path / "t.ply", TETRA_V, TETRA_F, binary=binary))
    np.testing.assert_allclose(ply["vertex"], TETRA_V)
    np.testing.assert_array_equal(ply["face"], TETRA_F)


@pytest.mark.parametrize("binary", [True, False])
def test_ply_points_round_trip(tmp_path, binary):
    pts = np.random.default_rng(0).normal(size=(50, 3))
    ply = read_ply(write_ply_points(tmp_path / "p.ply", pts, binary=binary))
    np.testing.assert_allclose(ply["vertex"], pts, rtol=1e-6, atol=1e-6)
    empty = read_ply(write_ply_points(tmp_path / "e.ply", np.zeros((0, 3)), binary=binary))
    assert empty["vertex"].shape[0] == 0


def test_obj(tmp_path):
    lines = write_obj(tmp_path / "t.obj", TETRA_V, TETRA_F).read_text().splitlines()
    v = np.array([[float(x) for x in line.split()[1:]] for line in lines if line.startswith("v ")])
    f = np.array([[int(x) for x in line.split()[1:]] for line in lines if line.startswith("f ")])
    np.testing.assert_allclose(v, TETRA_V)
    np.testing.assert_array_equal(f, TETRA_F + 1)  # OBJ indices are 1-based


def test_exports_reject_bad_input(tmp_path):
    with pytest.raises(ValueError, match="shape"):
        write_ply_points(tmp_path / "x.ply", np.zeros((4, 2)))
    with pytest.raises(ValueError, match="only 4 vertices"):
        write_ply_mesh(tmp_path / "x.ply", TETRA_V, TETRA_F + 1)
    with pytest.raises(ValueError, match="finite"):
        write_obj(tmp_path / "x.obj", np.full((3, 3), np.nan), [[0, 1, 2]])


def test_eval_prints_the_accuracy_table(capture, tmp_path, capsys):
    out = tmp_path / "res"
    main(["run", str(capture), "-o", str(out), *GRID])
    capsys.readouterr()
    assert main(["eval", str(out), str(capture)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "MPJPE" in text and "PCK@50" in text
    assert all(name in text for name in KEYPOINT_NAMES)


def test_eval_of_a_missing_file_is_one_error_line(capture, tmp_path, capsys):
    assert main(["eval", str(tmp_path / "nothing.json"), str(capture)]) == EXIT_USAGE
    assert len(error_lines(capsys.readouterr().err)) == 1


# --- progress and --quiet ------------------------------------------------------------------------------------------
def _terminal(monkeypatch) -> None:
    """Make rich treat the captured stdout as a wide terminal, so the progress bar is drawn."""
    monkeypatch.setenv("TTY_COMPATIBLE", "1")
    monkeypatch.setenv("COLUMNS", "160")


def test_run_progress_shows_frames_per_second(capture, tmp_path, capsys, monkeypatch):
    _terminal(monkeypatch)
    assert main(["run", str(capture), "-o", str(tmp_path / "res"), "--workers", "1", *GRID]) == EXIT_OK
    out = capsys.readouterr().out
    assert re.search(r"\d+\.\d frames/s", out), out
    assert "3/3" in out and "frame 2: ok" in out and "frames: 3" in out


@pytest.mark.parametrize("command", ["run", "demo"])
def test_quiet_prints_only_where_results_are(capture, tmp_path, capsys, monkeypatch, command):
    _terminal(monkeypatch)
    out_dir = tmp_path / "res"
    if command == "run":
        argv, last = ["run", str(capture), "-o", str(out_dir), "--workers", "1", "-q", *GRID], "wrote "
    else:
        argv, last = ["demo", str(out_dir), "--quiet", *GRID], "results: "
    assert main(argv) == EXIT_OK
    captured = capsys.readouterr()
    lines = [line for line in captured.out.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(last) and "keypoints3d.json" in lines[0], captured.out
    assert "\x1b" not in captured.out and "frames/s" not in captured.out and PER_FRAME_NOTE not in captured.out
    assert captured.err == ""
    result = out_dir if command == "run" else out_dir / "result"
    assert len(_frame_records(result)) == (3 if command == "run" else 20)


def test_quiet_reports_failed_frames_on_stderr(capture, tmp_path, capsys):
    cap = tmp_path / "cap"
    shutil.copytree(capture, cap)
    empty = np.zeros((120, 160), np.uint8)
    import cv2

    for cam in ("01", "02", "03", "04"):
        cv2.imwrite(str(cap / "mask" / cam / "000001.png"), empty)
    out = tmp_path / "res"
    assert main(["run", str(cap), "-o", str(out), "--workers", "1", "-q", "--silhouettes", "mask", *GRID]) == EXIT_FRAMES_FAILED
    captured = capsys.readouterr()
    assert error_lines(captured.err) == ["hullpose: error: 1 of 3 frames failed (see log.jsonl for the reason of each)"]
    written = ", ".join(str(out / n) for n in ("keypoints3d.json", "skeleton.json", "log.jsonl"))
    assert [line for line in captured.out.splitlines() if line.strip()] == [f"wrote {written}"]
    # the failed frame between two tracked ones is filled by tracking, and flagged as such
    doc = json.loads((out / "keypoints3d.json").read_text())
    filled = np.array(doc["frames"][1]["keypoints3d"], dtype=float)
    assert np.all(np.isfinite(filled)) and np.all(filled[:, 3] < 0.5)
    states = [f["state"] for f in json.loads((out / "skeleton.json").read_text())["frames"]]
    assert states == ["tracked", "filled", "tracked"]
    assert json.loads((out / "log.jsonl").read_text().splitlines()[-1])["tracking"]["filled"] == [1]


class _FakeTask:
    """Just the speed fields of a rich task that :class:`cli.FramesPerSecondColumn` reads."""

    def __init__(self, speed, finished_speed=None) -> None:
        self.speed, self.finished_speed = speed, finished_speed


def test_frames_per_second_column():
    column = cli.FramesPerSecondColumn()
    assert column.render(_FakeTask(None)).plain == "? frames/s"
    assert column.render(_FakeTask(12.345)).plain == "12.3 frames/s"
    assert column.render(_FakeTask(None, finished_speed=4.0)).plain == "4.0 frames/s"
    progress = cli._progress(cli.Console())
    assert any(isinstance(c, cli.FramesPerSecondColumn) for c in progress.columns)
    assert any(isinstance(c, cli.TimeRemainingColumn) for c in progress.columns)


def test_a_fault_in_tracking_keeps_the_per_frame_keypoints(capture, tmp_path, capsys, monkeypatch):
    import hullpose.pipeline as pipeline

    def broken(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(pipeline, "track_sequence", broken)
    out = tmp_path / "res"
    assert main(["run", str(capture), "-o", str(out), "--workers", "1", *GRID]) == EXIT_OK
    assert "not tracked, keypoints are per frame: tracking failed (unexpected RuntimeError: a bug)" in capsys.readouterr().out
    doc = json.loads((out / "keypoints3d.json").read_text())
    assert len(doc["frames"]) == 3 and not (out / "skeleton.json").exists()
