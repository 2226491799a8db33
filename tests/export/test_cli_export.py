"""``hullpose export``: the command line over the exports."""

from __future__ import annotations

import pytest
from export_results import gappy_result, tracked_result, walk_points  # noqa: F401  (fixtures)

from hullpose.cli import EXIT_OK, EXIT_USAGE, main
from hullpose.export import export_result
from hullpose.export.fit import FIT_NOTE


@pytest.mark.parametrize("fmt", ["bvh", "trc", "c3d", "csv"])
def test_export_writes_the_file_it_names(tracked_result, tmp_path, capsys, fmt):
    out, _ = tracked_result
    target = tmp_path / "sub" / f"walk.{fmt}"
    assert main(["export", str(out), "--format", fmt, "-o", str(target)]) == EXIT_OK
    captured = capsys.readouterr()
    assert target.is_file() and target.stat().st_size > 1000
    assert f"wrote {target}" in captured.out and captured.err == ""
    assert [p.name for p in target.parent.iterdir()] == [target.name]  # no temporary left behind


def test_bvh_of_a_no_track_run_says_it_fits_on_stderr(gappy_result, capsys):
    out, _ = gappy_result
    assert main(["export", str(out), "--format", "bvh"]) == EXIT_OK
    captured = capsys.readouterr()
    assert (out / "motion.bvh").is_file()
    assert FIT_NOTE.format(out=out).split(":")[0] in captured.err and "fitting" not in captured.out


def test_export_errors_are_one_line(tmp_path, capsys):
    assert main(["export", str(tmp_path / "nothing"), "--format", "csv"]) == EXIT_USAGE
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("hullpose: error: ")
    (tmp_path / "keypoints3d.json").write_text("{}")
    assert main(["export", str(tmp_path), "--format", "trc"]) == EXIT_USAGE
    assert capsys.readouterr().err.startswith("hullpose: error: ")


@pytest.mark.parametrize("command", ["export", "view", "overlay"])
def test_help_of_the_new_commands(command, capsys):
    assert main([command, "--help"]) == EXIT_OK
    out = capsys.readouterr().out
    assert f"usage: hullpose {command}" in out and "exit codes:" in out


def test_a_keypoints_file_finds_the_skeleton_beside_it(tracked_result):
    out, _ = tracked_result
    notes = []
    export_result(out / "keypoints3d.json", "bvh", out / "file.bvh", say=notes.append)
    assert notes == []  # skeleton.json beside the file was used


def test_the_viewer_shows_the_tracked_skeleton(tracked_result):
    import numpy as np

    from hullpose.view import build_scene

    from export_results import FRAMES, FPS
    from hullpose.io.keypoints import read_keypoints, write_keypoints

    out, motion = tracked_result
    _, kp, _ = read_keypoints(out / "keypoints3d.json")
    kp[..., 2] += 0.1  # keypoints3d.json no longer agrees with skeleton.json: the page must show the latter
    write_keypoints(out / "keypoints3d.json", FRAMES, kp, fps=FPS)
    scene = build_scene(out)
    assert "tracked skeleton" in scene["title"]
    assert np.allclose(np.array(scene["keypoints"], float), motion.keypoints(), atol=1e-4)
