"""Calibration readers and writers: round trips, hand-written files in each format's real syntax, projection
against OpenCV, RQ decomposition of projection matrices, auto-detection, and errors that name the file."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hullpose.io import calibration as cal
from hullpose.io.cameras import Camera, CameraGroup, look_at
from hullpose.errors import CalibrationError

DIST5 = np.array([-0.21, 0.07, 0.0013, -0.0021, -0.012])
DIST8 = np.array([0.12, -0.05, 0.001, -0.002, 0.01, 0.03, -0.012, 0.004])
X_TEST = np.array([[0.1, -0.2, 1.0], [0.4, 0.3, 0.2], [-0.5, 0.1, 1.7], [0.0, 0.0, 0.9]])


def _cams(distorted: bool = True) -> list[Camera]:
    """Three cameras around the origin: no distortion, 5 and 8 coefficients (none at all for ``distorted=False``)."""
    cams = []
    for i, d in enumerate([None, DIST5, DIST8]):
        a = 2 * math.pi * i / 3 + 0.3
        R, t = look_at(np.array([3.5 * math.cos(a), 3.5 * math.sin(a), 1.2 + 0.4 * i]), np.array([0.0, 0.0, 0.9]))
        K = np.array([[1100.0 + 37 * i, 0.0, 639.5 - 3 * i], [0.0, 1103.0 + 11 * i, 479.5 + 2 * i], [0.0, 0.0, 1.0]])
        cams.append(Camera(f"cam{i:02d}", K, d if distorted else None, R, t, (1280, 960)))
    return cams


def _cv_project(K, dist, R, t, X) -> np.ndarray:
    d = np.zeros(5) if dist is None else np.asarray(dist, float)
    uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cv2.Rodrigues(np.asarray(R, float))[0], np.asarray(t, float), K, d)
    return uv[:, 0, :]


# --- round trips ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", cal.FORMATS)
def test_write_read_round_trip(fmt, tmp_path):
    cams = _cams(distorted=fmt != "projection")  # a projection matrix has no distortion
    cal.save_calibration(CameraGroup(cams), tmp_path, fmt)
    detected, group = cal.load_calibration(tmp_path)
    assert detected == fmt
    assert group.names == [c.name for c in cams]
    tol = 1e-8 if fmt == "projection" else 1e-12  # text matrices keep 12 significant digits
    for got, ref in zip(group, cams):
        np.testing.assert_allclose(got.K, ref.K, rtol=tol, atol=tol * 1e3)
        np.testing.assert_allclose(got.R, ref.R, atol=tol)
        np.testing.assert_allclose(got.t, ref.t, atol=tol)
        np.testing.assert_allclose(got.dist, ref.dist, atol=1e-15)
        assert got.size == (None if fmt == "projection" else ref.size)


@pytest.mark.parametrize("fmt", cal.FORMATS)
def test_each_reader_projects_like_opencv(fmt, tmp_path):
    cams = _cams(distorted=fmt != "projection")
    cal.save_calibration(CameraGroup(cams), tmp_path, fmt)
    _, group = cal.load_calibration(tmp_path)
    for got, ref in zip(group, cams):
        expected = _cv_project(ref.K, None if fmt == "projection" else ref.dist, ref.R, ref.t, X_TEST)
        assert np.abs(got.project(X_TEST) - expected).max() < 1e-6


def test_writing_distortion_to_projection_matrices_is_refused(tmp_path):
    with pytest.raises(CalibrationError, match="distortion"):
        cal.save_calibration(CameraGroup(_cams()), tmp_path, "projection")
    with pytest.raises(ValueError, match="unknown calibration format"):
        cal.save_calibration(CameraGroup(_cams()), tmp_path, "nope")


# --- hand-written files ------------------------------------------------------------------------------------
# A rotation of 90 degrees about +z: Rodrigues (0, 0, pi/2) is [[0, -1, 0], [1, 0, 0], [0, 0, 1]].
RZ90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
K_HAND = np.array([[1000.0, 0.0, 320.0], [0.0, 1010.0, 240.0], [0.0, 0.0, 1.0]])


def _check_hand_camera(cam: Camera, *, size=(640, 480), dist=(-0.1, 0.01, 0.001, 0.002, 0.0003)):
    np.testing.assert_allclose(cam.K, K_HAND)
    np.testing.assert_allclose(cam.R, RZ90, atol=1e-12)
    np.testing.assert_allclose(cam.t, [0.1, -0.2, 3.0])
    np.testing.assert_allclose(cam.dist[: len(dist)], dist)
    assert cam.size == size
    # the world point (0.2, 0.1, 0) is at camera (-0.1 + 0.1, 0.2 - 0.2, 3) = (0, 0, 3): the principal point
    np.testing.assert_allclose(cam.project(np.array([[0.2, 0.1, 0.0]])), [[320.0, 240.0]], atol=1e-9)


EASYMOCAP_INTRI = """%YAML:1.0
---
names:
   - "01"
K_01: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1000., 0., 320., 0., 1010., 240., 0., 0., 1. ]
dist_01: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.1, 0.01, 0.001, 0.002, 0.0003 ]
H_01: 480
W_01: 640
"""

EASYMOCAP_EXTRI = """%YAML:1.0
---
names:
   - "01"
R_01: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 1.5707963267948966 ]
T_01: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0.1, -0.2, 3. ]
"""


def test_hand_written_easymocap(tmp_path):
    (tmp_path / "intri.yml").write_text(EASYMOCAP_INTRI)
    (tmp_path / "extri.yml").write_text(EASYMOCAP_EXTRI)
    fmt, group = cal.load_calibration(tmp_path)
    assert fmt == "easymocap" and group.names == ["01"]
    _check_hand_camera(group["01"])


def test_hand_written_easymocap_rot_wins_over_rodrigues(tmp_path):
    # ZJU-MoCap files carry both; Rot (3x3) is used, here it disagrees with a zero Rodrigues vector
    (tmp_path / "intri.yml").write_text(EASYMOCAP_INTRI)
    extri = EASYMOCAP_EXTRI.replace("1.5707963267948966", "0.") + (
        "Rot_01: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 0., -1., 0., 1., 0., 0., 0., 0., 1. ]\n"
    )
    (tmp_path / "extri.yml").write_text(extri)
    _check_hand_camera(cal.load_calibration(tmp_path)[1]["01"])


def test_hand_written_projection_matrix(tmp_path):
    # P = K [R | t] with K_HAND, R = RZ90, t = (0.1, -0.2, 3), worked out by hand:
    # row 0 = 1000 * (0, -1, 0, 0.1) + 320 * (0, 0, 1, 3) = (0, -1000, 320, 1060)
    # row 1 = 1010 * (1, 0, 0, -0.2) + 240 * (0, 0, 1, 3) = (1010, 0, 240, 518)
    # row 2 = (0, 0, 1, 3); the file stores -2.5 P (a projection matrix is defined up to scale)
    (tmp_path / "calibration").mkdir()
    rows = np.array([[0, -1000, 320, 1060], [1010, 0, 240, 518], [0, 0, 1, 3]], float) * -2.5
    (tmp_path / "calibration" / "cam00.txt").write_text("\n".join(" ".join(f"{v:.6f}" for v in r) for r in rows) + "\n")
    fmt, group = cal.load_calibration(tmp_path)
    assert fmt == "projection" and group.names == ["cam00"]
    _check_hand_camera(group["cam00"], size=None, dist=())


OPENCV_YML = """%YAML:1.0
---
CameraMatrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1000., 0., 320., 0., 1010., 240., 0., 0., 1. ]
DistortionCoeffs: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.1, 0.01, 0.001, 0.002, 0.0003 ]
Rotation: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 0., -1., 0., 1., 0., 0., 0., 0., 1. ]
Translation: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0.1, -0.2, 3. ]
ImageSize: [ 640, 480 ]
"""

OPENCV_XML = """<?xml version="1.0"?>
<opencv_storage>
<CameraMatrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>1000. 0. 320. 0. 1010. 240. 0. 0. 1.</data></CameraMatrix>
<DistortionCoeffs type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>-0.1 0.01 0.001 0.002 0.0003</data></DistortionCoeffs>
<Rotation type_id="opencv-matrix">
  <rows>3</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>0. 0. 1.5707963267948966</data></Rotation>
<Translation type_id="opencv-matrix">
  <rows>1</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>0.1 -0.2 3.</data></Translation>
<ImageSize>640 480</ImageSize>
</opencv_storage>
"""


def test_hand_written_opencv_yml_and_xml(tmp_path):
    calib = tmp_path / "calibration"
    calib.mkdir()
    (calib / "left.yml").write_text(OPENCV_YML)
    (calib / "right.xml").write_text(OPENCV_XML)
    fmt, group = cal.load_calibration(tmp_path)
    assert fmt == "opencv" and group.names == ["left", "right"]
    _check_hand_camera(group["left"])
    _check_hand_camera(group["right"])


TOML_TEXT = """[cam_0]
name = "cam_0"
size = [ 640.0, 480.0,]
matrix = [ [ 1000.0, 0.0, 320.0,], [ 0.0, 1010.0, 240.0,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.1, 0.01, 0.001, 0.002, 0.0003,]
rotation = [ 0.0, 0.0, 1.5707963267948966,]
translation = [ 0.1, -0.2, 3.0,]
fisheye = false

[metadata]
adjusted = false
error = 0.0
"""


def test_hand_written_toml(tmp_path):
    (tmp_path / "calibration.toml").write_text(TOML_TEXT)
    fmt, group = cal.load_calibration(tmp_path)
    assert fmt == "toml" and group.names == ["cam_0"]
    _check_hand_camera(group["cam_0"])


def test_hand_written_files_project_like_opencv(tmp_path):
    (tmp_path / "calibration.toml").write_text(TOML_TEXT)
    cam = cal.read_toml(tmp_path / "calibration.toml")[0]
    ref = _cv_project(K_HAND, [-0.1, 0.01, 0.001, 0.002, 0.0003], RZ90, [0.1, -0.2, 3.0], X_TEST)
    assert np.abs(cam.project(X_TEST) - ref).max() < 1e-6


# --- RQ decomposition --------------------------------------------------------------------------------------
def _rotation_from(q) -> np.ndarray:
    q = np.asarray(q, float)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@settings(max_examples=60, deadline=None)
@given(
    q=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1),
    f=st.floats(100, 5000),
    aspect=st.floats(0.8, 1.25),
    skew=st.floats(-3, 3),
    c=st.tuples(st.floats(0, 2000), st.floats(0, 2000)),
    t=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
    scale=st.floats(1e-6, 1e6),
    negative=st.booleans(),
)
def test_decompose_projection_recovers_k_r_t(q, f, aspect, skew, c, t, scale, negative):
    R = _rotation_from(q)
    K = np.array([[f, skew, c[0]], [0.0, f * aspect, c[1]], [0.0, 0.0, 1.0]])
    t = np.array(t)
    P = (-scale if negative else scale) * K @ np.hstack([R, t[:, None]])
    K2, R2, t2 = cal.decompose_projection(P)
    np.testing.assert_allclose(K2, K, rtol=1e-8, atol=1e-7 * f)
    np.testing.assert_allclose(R2, R, atol=1e-9)
    np.testing.assert_allclose(t2, t, atol=1e-8 * max(1.0, np.abs(t).max()))
    assert np.linalg.det(R2) > 0 and K2[0, 0] > 0 and K2[1, 1] > 0 and K2[2, 2] == pytest.approx(1.0)


def test_decompose_projection_rejects_bad_matrices():
    with pytest.raises(CalibrationError, match="3x4"):
        cal.decompose_projection(np.eye(3))
    with pytest.raises(CalibrationError, match="singular"):
        cal.decompose_projection(np.hstack([np.ones((3, 3)), np.ones((3, 1))]))


# --- auto-detection --------------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", cal.FORMATS)
def test_detect_format(fmt, tmp_path):
    cal.save_calibration(CameraGroup(_cams(distorted=False)), tmp_path, fmt)
    name, reader = cal.detect_format(tmp_path)
    assert name == fmt
    assert [c.name for c in reader()] == ["cam00", "cam01", "cam02"]


def test_detect_format_toml_with_another_name_and_pyproject(tmp_path):
    (tmp_path / "pyproject.toml").write_text("[project]\nname = 'x'\n")
    (tmp_path / "Calib_scene.toml").write_text(TOML_TEXT)
    fmt, group = cal.load_calibration(tmp_path)
    assert fmt == "toml" and group.names == ["cam_0"]


def test_no_calibration_names_the_folder(tmp_path):
    with pytest.raises(CalibrationError, match=str(tmp_path)):
        cal.load_calibration(tmp_path)


# --- bad input: CalibrationError naming the file -----------------------------------------------------------
def _fs_matrix(key: str, rows: int, cols: int, data) -> str:
    return f"{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {', '.join(map(str, data))} ]\n"


BAD_EASYMOCAP = {
    "missing K": ("intri.yml", EASYMOCAP_INTRI.split("K_01")[0] + "H_01: 480\n", "K_01"),
    "missing names": ("intri.yml", "%YAML:1.0\n---\n" + _fs_matrix("K_01", 3, 3, K_HAND.ravel()), "names"),
    "K shape": ("intri.yml", EASYMOCAP_INTRI.replace("cols: 3\n   dt: d\n   data: [ 1000., 0., 320., 0., 1010., 240., 0., 0., 1. ]", "cols: 2\n   dt: d\n   data: [ 1000., 0., 0., 1010., 0., 0. ]"), "K_01"),
    "K not intrinsic": ("intri.yml", EASYMOCAP_INTRI.replace("0., 0., 1. ]", "0., 0., 2. ]"), "K is not"),
    "missing T": ("extri.yml", EASYMOCAP_EXTRI.split("T_01")[0], "T_01"),
    "T shape": ("extri.yml", EASYMOCAP_EXTRI.split("T_01")[0] + _fs_matrix("T_01", 2, 1, [0.1, 0.2]), "T_01"),
    "R reflection": ("extri.yml", EASYMOCAP_EXTRI + _fs_matrix("Rot_01", 3, 3, [1, 0, 0, 0, 1, 0, 0, 0, -1]), "rotation"),
    "R scaled": ("extri.yml", EASYMOCAP_EXTRI + _fs_matrix("Rot_01", 3, 3, [2, 0, 0, 0, 2, 0, 0, 0, 2]), "rotation"),
    "garbage": ("extri.yml", "\x00\x01\x02 not yaml at all \xff" * 3, "extri.yml"),
}


@pytest.mark.parametrize("case", list(BAD_EASYMOCAP), ids=list(BAD_EASYMOCAP))
def test_bad_easymocap_names_the_file(case, tmp_path):
    which, text, what = BAD_EASYMOCAP[case]
    (tmp_path / "intri.yml").write_text(EASYMOCAP_INTRI)
    (tmp_path / "extri.yml").write_text(EASYMOCAP_EXTRI)
    (tmp_path / which).write_text(text, encoding="latin-1")
    with pytest.raises(CalibrationError) as exc:
        cal.load_calibration(tmp_path)
    msg = str(exc.value)
    assert str(tmp_path / which) in msg
    assert what in msg


def test_easymocap_missing_extri_names_it(tmp_path):
    (tmp_path / "intri.yml").write_text(EASYMOCAP_INTRI)
    with pytest.raises(CalibrationError, match=r"extri\.yml: file not found"):
        cal.load_calibration(tmp_path)


def test_binary_filestorage_names_the_file(tmp_path):
    path = tmp_path / "calibration" / "cam.yml"
    path.parent.mkdir()
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(CalibrationError, match=str(path)):
        cal.load_calibration(tmp_path)


BAD_OPENCV = {
    "missing CameraMatrix": (OPENCV_YML.split("DistortionCoeffs")[0].replace("CameraMatrix", "Camera"), "CameraMatrix"),
    "missing Translation": (OPENCV_YML.split("Translation")[0], "Translation"),
    "Rotation shape": (OPENCV_YML.replace("Rotation: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 0., -1., 0., 1., 0., 0., 0., 0., 1. ]", _fs_matrix("Rotation", 2, 2, [1, 0, 0, 1]).rstrip("\n")), "Rotation"),
    "Rotation not a rotation": (OPENCV_YML.replace("data: [ 0., -1., 0., 1., 0., 0., 0., 0., 1. ]", "data: [ 0., -1., 0., 1., 0., 0., 0., 0., 3. ]"), "rotation"),
    "DistortionCoeffs length": (OPENCV_YML.replace("cols: 5\n   dt: d\n   data: [ -0.1, 0.01, 0.001, 0.002, 0.0003 ]", "cols: 3\n   dt: d\n   data: [ -0.1, 0.01, 0.001 ]"), "DistortionCoeffs"),
}


@pytest.mark.parametrize("case", list(BAD_OPENCV), ids=list(BAD_OPENCV))
def test_bad_opencv_names_the_file(case, tmp_path):
    text, what = BAD_OPENCV[case]
    path = tmp_path / "calibration" / "cam1.yml"
    path.parent.mkdir()
    path.write_text(text)
    with pytest.raises(CalibrationError) as exc:
        cal.load_calibration(tmp_path)
    assert str(path) in str(exc.value) and what in str(exc.value)


BAD_TOML = {
    "missing matrix": (TOML_TEXT.replace("matrix =", "matrx ="), "matrix"),
    "missing translation": (TOML_TEXT.replace("translation =", "# translation ="), "translation"),
    "matrix shape": (TOML_TEXT.replace("[ 0.0, 0.0, 1.0,],]", "]"), "matrix"),
    "rotation shape": (TOML_TEXT.replace("rotation = [ 0.0, 0.0, 1.5707963267948966,]", "rotation = [ 0.0, 1.0 ]"), "rotation"),
    "rotation not a rotation": (TOML_TEXT.replace("rotation = [ 0.0, 0.0, 1.5707963267948966,]", "rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]"), "rotation"),
    "translation shape": (TOML_TEXT.replace("translation = [ 0.1, -0.2, 3.0,]", "translation = [ 0.1, -0.2 ]"), "translation"),
    "matrix not numbers": (TOML_TEXT.replace("1000.0", '"f"'), "malformed"),
    "size": (TOML_TEXT.replace("size = [ 640.0, 480.0,]", "size = [ 640.0 ]"), "size"),
    "fisheye": (TOML_TEXT.replace("fisheye = false", "fisheye = true"), "fisheye"),
    "not toml": ("[cam_0\nname = ", "TOML"),
    "no cameras": ("[metadata]\nerror = 0.0\n", "no camera"),
}


@pytest.mark.parametrize("case", list(BAD_TOML), ids=list(BAD_TOML))
def test_bad_toml_names_the_file(case, tmp_path):
    text, what = BAD_TOML[case]
    path = tmp_path / "calibration.toml"
    path.write_text(text)
    with pytest.raises(CalibrationError) as exc:
        cal.load_calibration(tmp_path)
    assert str(path) in str(exc.value) and what in str(exc.value)


def test_non_utf8_toml_names_the_file(tmp_path):
    path = tmp_path / "calibration.toml"
    path.write_bytes(b"\xff\xfe[cam]\x00")
    with pytest.raises(CalibrationError, match=str(path)):
        cal.load_calibration(tmp_path)


@pytest.mark.parametrize(
    "text, what",
    [
        ("1 2 3\n4 5 6\n", "3x4"),
        (" ".join(["1"] * 11), "3x4"),
        ("1 2 3 4\n5 6 x 8\n9 10 11 12\n", "not a text matrix"),
        (" ".join(["0"] * 12), "singular"),
    ],
)
def test_bad_projection_matrix_names_the_file(text, what, tmp_path):
    path = tmp_path / "calibration" / "cam03.txt"
    path.parent.mkdir()
    path.write_text(text)
    with pytest.raises(CalibrationError) as exc:
        cal.load_calibration(tmp_path)
    assert str(path) in str(exc.value) and what in str(exc.value)


def test_projection_matrix_on_one_line_is_accepted(tmp_path):
    P = K_HAND @ np.hstack([RZ90, np.array([[0.1], [-0.2], [3.0]])])
    (tmp_path / "calibration").mkdir()
    (tmp_path / "calibration" / "a.txt").write_text(" ".join(repr(float(v)) for v in P.ravel()))
    _check_hand_camera(cal.load_calibration(tmp_path)[1]["a"], size=None, dist=())


def test_missing_opencv_file_names_it(tmp_path):
    path = tmp_path / "nope.yml"
    with pytest.raises(CalibrationError, match=str(path)):
        cal.read_opencv_camera(path)


def test_duplicate_camera_names_name_the_folder(tmp_path):
    text = TOML_TEXT + TOML_TEXT.replace("[cam_0]", "[cam_1]").replace("[metadata]\nadjusted = false\nerror = 0.0\n", "")
    (tmp_path / "calibration.toml").write_text(text.replace("[metadata]\nadjusted = false\nerror = 0.0\n", "", 1))
    with pytest.raises(CalibrationError, match="unique"):
        cal.load_calibration(tmp_path)


def test_up_and_units_are_passed_through(tmp_path):
    cal.save_calibration(CameraGroup(_cams()), tmp_path, "toml")
    _, group = cal.load_calibration(tmp_path, up="+y", units="mm")
    assert group.up == "+y" and group.units == "mm"


def test_writers_do_not_need_sizes(tmp_path):
    cams = [Camera(c.name, c.K, c.dist, c.R, c.t, None) for c in _cams()]
    for fmt in ("easymocap", "opencv", "toml"):
        folder = tmp_path / fmt
        cal.save_calibration(CameraGroup(cams), folder, fmt)
        assert all(c.size is None for c in cal.load_calibration(folder)[1])


def test_written_files_are_real_filestorage(tmp_path):
    # the easymocap files written by hullpose read back with plain OpenCV, keys as EasyMocap expects
    cal.write_easymocap(_cams(), tmp_path)
    fs = cv2.FileStorage(str(tmp_path / "extri.yml"), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(cv2.Rodrigues(fs.getNode("R_cam01").mat())[0], _cams()[1].R, atol=1e-12)
    np.testing.assert_allclose(fs.getNode("Rot_cam01").mat(), _cams()[1].R)
    assert fs.getNode("T_cam01").mat().shape == (3, 1)
    fs.release()
    fs = cv2.FileStorage(str(tmp_path / "intri.yml"), cv2.FILE_STORAGE_READ)
    assert [fs.getNode("names").at(i).string() for i in range(3)] == ["cam00", "cam01", "cam02"]
    assert fs.getNode("dist_cam01").mat().shape == (1, 5) and fs.getNode("dist_cam02").mat().shape == (1, 8)
    fs.release()


def test_paths_accept_str(tmp_path):
    cal.save_calibration(CameraGroup(_cams()), str(tmp_path), "easymocap")
    assert cal.load_calibration(str(tmp_path))[0] == "easymocap"
    assert isinstance(tmp_path, Path)
