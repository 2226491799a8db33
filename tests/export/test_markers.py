"""TRC, C3D and CSV exports: read back by other tools' readers (ezc3d, pandas) or the format's own layout."""

from __future__ import annotations

import numpy as np
import pytest
from export_results import FPS, FRAMES, GAPS, gappy_result, walk_points  # noqa: F401  (fixtures)

from hullpose.errors import HullposeError
from hullpose.export import export_result, read_markers
from hullpose.io.atomic import write_atomically
from hullpose.io.keypoints import KEYPOINT_NAMES


def trc_table(path) -> tuple[list[list[str]], np.ndarray]:
    """The five header lines split on tabs, and the data rows as floats (NaN for empty fields)."""
    lines = path.read_text().split("\n")
    header = [line.split("\t") for line in lines[:5]]
    assert lines[5] == ""  # the blank line before the data
    rows = [[float(v) if v else np.nan for v in line.split("\t")] for line in lines[6:] if line]
    return header, np.array(rows)


def test_trc_header_and_values(gappy_result):
    out, kp = gappy_result
    header, rows = trc_table(export_result(out, "trc"))
    assert header[0][:3] == ["PathFileType", "4", "(X/Y/Z)"] and header[0][3] == "motion.trc"
    fields = dict(zip(header[1], header[2]))
    assert float(fields["DataRate"]) == FPS and float(fields["CameraRate"]) == FPS and float(fields["OrigDataRate"]) == FPS
    assert int(fields["NumFrames"]) == len(FRAMES) and int(fields["NumMarkers"]) == 18 and fields["Units"] == "m"
    assert int(fields["OrigDataStartFrame"]) == FRAMES[0] + 1 and int(fields["OrigNumFrames"]) == len(FRAMES)
    assert header[3][:2] == ["Frame#", "Time"] and header[3][2::3] == list(KEYPOINT_NAMES)
    assert header[4][2:5] == ["X1", "Y1", "Z1"] and header[4][-1] == "Z18" and len(header[4]) == 2 + 3 * 18
    assert rows.shape == (len(FRAMES), 2 + 3 * 18)
    assert np.array_equal(rows[:, 0], np.arange(1, len(FRAMES) + 1))
    assert np.allclose(rows[:, 1], np.array(FRAMES) / FPS, atol=1e-6)
    xyz = rows[:, 2:].reshape(len(FRAMES), 18, 3)
    world = kp[..., :3]
    assert np.allclose(xyz[..., 0], world[..., 0], atol=1e-6, equal_nan=True)  # X = x
    assert np.allclose(xyz[..., 1], world[..., 2], atol=1e-6, equal_nan=True)  # Y = z (up)
    assert np.allclose(xyz[..., 2], -world[..., 1], atol=1e-6, equal_nan=True)  # Z = -y
    missing = np.isnan(xyz).any(axis=-1)
    assert sorted(zip(*np.nonzero(missing))) == sorted(GAPS) and np.isnan(xyz[missing]).all()


def test_c3d_reads_back_with_ezc3d(gappy_result):
    ezc3d = pytest.importorskip("ezc3d")
    out, kp = gappy_result
    c = ezc3d.c3d(str(export_result(out, "c3d")))
    point = c["parameters"]["POINT"]
    assert list(point["LABELS"]["value"]) == list(KEYPOINT_NAMES)
    assert point["UNITS"]["value"] == ["m"] and point["RATE"]["value"][0] == pytest.approx(FPS)
    xyz = np.transpose(c["data"]["points"][:3], (2, 1, 0))
    residuals = c["data"]["meta_points"]["residuals"][0].T
    found = kp[..., 3] > 0
    assert np.abs(xyz[found] - kp[..., :3][found]).max() < 1e-3
    assert np.array_equal(residuals < 0, ~found) and np.all(residuals[~found] == -1)
    assert sorted(zip(*np.nonzero(~found))) == sorted(GAPS)


def test_csv_reads_in_one_pandas_call(gappy_result):
    pd = pytest.importorskip("pandas")
    out, kp = gappy_result
    table = pd.read_csv(export_result(out, "csv"))
    assert list(table.columns[:6]) == ["frame", "time", "head_x", "head_y", "head_z", "head_conf"] and len(table.columns) == 2 + 4 * 18
    assert table["frame"].tolist() == FRAMES
    assert np.allclose(table["time"], np.array(FRAMES) / FPS)
    for k, name in enumerate(KEYPOINT_NAMES):
        xyz = table[[f"{name}_x", f"{name}_y", f"{name}_z"]].to_numpy()
        assert np.allclose(xyz, kp[:, k, :3], atol=1e-6, equal_nan=True)
        assert np.allclose(table[f"{name}_conf"], kp[:, k, 3])
    row, k = GAPS[0]
    assert table.loc[row, f"{KEYPOINT_NAMES[k]}_x"] != table.loc[row, f"{KEYPOINT_NAMES[k]}_x"]  # NaN, not 0
    assert ",,," in (out / "motion.csv").read_text()  # empty fields, never zeros


def test_export_refuses_uneven_frames_and_a_missing_fps(tmp_path, walk_points):
    from hullpose.io.keypoints import write_keypoints

    kp = np.concatenate([walk_points[:3], np.ones((3, 18, 1))], axis=-1)
    write_keypoints(tmp_path / "keypoints3d.json", [0, 1, 3], kp, fps=30.0)
    with pytest.raises(HullposeError, match="evenly spaced"):
        read_markers(tmp_path)
    write_keypoints(tmp_path / "keypoints3d.json", [0, 2, 4], kp, fps=None)
    with pytest.raises(HullposeError, match="--fps"):
        read_markers(tmp_path)
    assert read_markers(tmp_path, fps=30.0).rate == 15.0  # every second frame


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "motion.c3d"
    path.write_text("old")

    def broken(tmp):
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        write_atomically(path, broken)
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["motion.c3d"]
