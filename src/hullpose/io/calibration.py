"""Calibration readers and writers for the formats multi-camera studios use.

Formats (auto-detected by :func:`load_calibration` from a capture folder):

``easymocap``
    EasyMocap / ZJU-MoCap ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage): ``names``, ``K_<cam>``,
    ``dist_<cam>``, ``R_<cam>`` (Rodrigues) and/or ``Rot_<cam>`` (3×3), ``T_<cam>``.
``projection``
    One plain-text 3×4 projection matrix per camera, ``calibration/<cam>.txt`` (INRIA 4D-repository
    style, ``np.loadtxt``), decomposed into K, R, t by RQ.
``opencv``
    One OpenCV FileStorage file per camera, ``calibration/<cam>.yml|yaml|xml`` with ``CameraMatrix``,
    ``DistortionCoeffs``, ``Rotation`` (Rodrigues or 3×3), ``Translation`` and optionally ``ImageSize``.
``toml``
    Pose2Sim / aniposelib ``calibration.toml``: ``[cam_x]`` tables with ``name``, ``size``, ``matrix``,
    ``distortions``, ``rotation`` (Rodrigues), ``translation``.
"""

from __future__ import annotations

import re

import sys
import warnings
from pathlib import Path
from typing import Callable

import cv2
import numpy as np
import scipy.linalg

from hullpose.io.cameras import Camera, CameraGroup
from hullpose.errors import CalibrationError, HullposeError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FORMATS = ("easymocap", "projection", "opencv", "toml")
_FS_SUFFIXES = (".yml", ".yaml", ".xml", ".json")


# --- helpers ---------------------------------------------------------------------------------------------
def _open_fs(path: Path) -> cv2.FileStorage:
    if not path.is_file():
        raise CalibrationError(f"{path}: file not found")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # binary garbage surfaces as SystemError in some OpenCV builds
        detail = getattr(exc, "err", None) or str(exc.__cause__ or exc)
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file ({detail.strip()})") from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file")
    root = fs.root()
    if not root.empty() and not root.isMap():  # a top-level list or scalar: getNode() would assert in OpenCV
        raise CalibrationError(f"{path}: not an OpenCV FileStorage mapping of named keys (its top level is a list or a value)")
    return fs


def _fs_mat(fs: cv2.FileStorage, key: str, path: Path, shapes: tuple[tuple[int, ...], ...], required: bool = True):
    try:
        return _fs_mat_unchecked(fs, key, path, shapes, required)
    except cv2.error as exc:  # a malformed node (e.g. an !!opencv-matrix whose data does not match rows x cols)
        detail = (getattr(exc, "err", None) or str(exc)).strip().splitlines()[-1]
        raise CalibrationError(f"{path}: key '{key}' is malformed ({detail})") from None


def _fs_mat_unchecked(fs: cv2.FileStorage, key: str, path: Path, shapes: tuple[tuple[int, ...], ...], required: bool):
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        if required:
            raise CalibrationError(f"{path}: missing key '{key}'")
        return None
    if node.isMap():
        _check_matrix_node(node, key, path)
    mat = node.mat() if node.isMap() else None
    if mat is None:
        if node.isSeq():
            items = [node.at(i) for i in range(node.size())]
            if not all(v.isInt() or v.isReal() for v in items):  # real() of a string or a list is DBL_MAX / 0
                raise CalibrationError(f"{path}: key '{key}' is a list with non-numeric entries")
            mat = np.array([v.real() for v in items])
        else:
            raise CalibrationError(f"{path}: key '{key}' is not a matrix")
    mat = np.asarray(mat, dtype=float)
    for shape in shapes:
        is_vector = len(shape) == 1 and mat.size == shape[0] and (mat.ndim == 1 or 1 in mat.shape)
        if is_vector or mat.shape == shape:
            return mat.reshape(shape)
    raise CalibrationError(f"{path}: '{key}' has shape {mat.shape}, expected one of {list(shapes)}")


def _check_matrix_node(node: cv2.FileNode, key: str, path: Path) -> None:
    """Refuse an ``!!opencv-matrix`` map whose rows, cols, dt and data do not agree, before OpenCV reads it.

    OpenCV does not check them: a matrix without ``cols`` (a damaged file) corrupted the heap in
    ``FileNode.mat()`` and aborted the process, which no ``except`` can catch.
    """
    rows, cols, dt, data = (node.getNode(k) for k in ("rows", "cols", "dt", "data"))
    ok = rows.isInt() and cols.isInt() and dt.isString() and data.isSeq()
    if ok:
        channels = re.match(r"\s*(\d*)", dt.string()).group(1)
        n_rows, n_cols = int(rows.real()), int(cols.real())
        ok = 0 <= n_rows <= 4096 and 0 <= n_cols <= 4096 and data.size() == n_rows * n_cols * int(channels or 1)
        ok = ok and all(data.at(i).isInt() or data.at(i).isReal() for i in range(data.size()))
    if not ok:
        raise CalibrationError(f"{path}: key '{key}' is not a well-formed opencv-matrix (rows, cols, dt and data must agree)")


def _rotation(vec_or_mat: np.ndarray) -> np.ndarray:
    a = np.asarray(vec_or_mat, dtype=float)
    if a.size == 3:
        return cv2.Rodrigues(a.reshape(3, 1))[0]
    return a.reshape(3, 3)


def _camera(name: str, K, dist, R, t, size, path: Path) -> Camera:
    try:
        return Camera(name, K, dist, R, t, size)
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def _write_fs_mat(fs: cv2.FileStorage, key: str, mat: np.ndarray) -> None:
    fs.write(key, np.asarray(mat, dtype=np.float64))


# --- EasyMocap / ZJU-MoCap ----------------------------------------------------------------------------------
def read_easymocap(intri: Path, extri: Path) -> list[Camera]:
    """Read EasyMocap ``intri.yml`` and ``extri.yml``."""
    intri, extri = Path(intri), Path(extri)
    fi, fe = _open_fs(intri), _open_fs(extri)
    node = fi.getNode("names")
    if node.empty():
        raise CalibrationError(f"{intri}: missing key 'names'")
    names = [node.at(i).string() for i in range(node.size())]
    if not names:
        raise CalibrationError(f"{intri}: 'names' is empty")
    cams = []
    for name in names:
        K = _fs_mat(fi, f"K_{name}", intri, ((3, 3),))
        dist = _fs_mat(fi, f"dist_{name}", intri, ((4,), (5,), (8,)), required=False)
        if dist is None:
            dist = _fs_mat(fi, f"D_{name}", intri, ((4,), (5,), (8,)), required=False)
        rot = _fs_mat(fe, f"Rot_{name}", extri, ((3, 3),), required=False)
        if rot is None:
            rot = _rotation(_fs_mat(fe, f"R_{name}", extri, ((3,), (3, 3))))
        t = _fs_mat(fe, f"T_{name}", extri, ((3,),))
        size = None
        h = fi.getNode(f"H_{name}")
        w = fi.getNode(f"W_{name}")
        if not h.empty() and not w.empty():
            for key, node in ((f"W_{name}", w), (f"H_{name}", h)):
                if not (node.isInt() or node.isReal()):  # real() of a string is DBL_MAX, not an error
                    raise CalibrationError(f"{intri}: '{key}' must be a number of pixels")
            size = (w.real(), h.real())  # Camera checks they are positive integers (not NaN / infinite)
        _camera(name, K, dist, np.eye(3), np.zeros(3), size, intri)  # intrinsics: blame the file they come from
        cams.append(_camera(name, K, dist, rot, t, size, extri))
    return cams


def write_easymocap(cameras: list[Camera], folder: Path) -> tuple[Path, Path]:
    """Write ``intri.yml`` and ``extri.yml`` into ``folder``; returns their paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    intri, extri = folder / "intri.yml", folder / "extri.yml"
    fi = cv2.FileStorage(str(intri), cv2.FILE_STORAGE_WRITE)
    fe = cv2.FileStorage(str(extri), cv2.FILE_STORAGE_WRITE)
    for fs in (fi, fe):
        fs.startWriteStruct("names", cv2.FILE_NODE_SEQ)
        for c in cameras:
            fs.write("", c.name)
        fs.endWriteStruct()
    for c in cameras:
        _write_fs_mat(fi, f"K_{c.name}", c.K)
        _write_fs_mat(fi, f"dist_{c.name}", c.dist[None, :5] if not np.any(c.dist[5:]) else c.dist[None, :])
        if c.size is not None:
            fi.write(f"H_{c.name}", int(c.size[1]))
            fi.write(f"W_{c.name}", int(c.size[0]))
        _write_fs_mat(fe, f"R_{c.name}", cv2.Rodrigues(c.R)[0])
        _write_fs_mat(fe, f"Rot_{c.name}", c.R)
        _write_fs_mat(fe, f"T_{c.name}", c.t[:, None])
    fi.release()
    fe.release()
    return intri, extri


# --- 3×4 projection matrices ------------------------------------------------------------------------------
def decompose_projection(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split a 3×4 projection matrix ``P ~ K [R | t]`` into ``K`` (K[2,2] = 1, positive focal lengths), ``R``, ``t``.

    Uses the RQ decomposition of the left 3×3 block; the overall sign of ``P`` is fixed so that ``det R = +1``.
    """
    P = np.asarray(P, dtype=float)
    if P.shape != (3, 4):
        raise CalibrationError(f"a projection matrix must be 3x4, got shape {P.shape}")
    M = P[:, :3]
    if abs(np.linalg.det(M)) <= 1e-12 * np.linalg.norm(M) ** 3:  # relative: P is only defined up to scale
        raise CalibrationError("projection matrix is singular (its left 3x3 block has rank < 3)")
    if np.linalg.det(M) < 0:
        P = -P
        M = P[:, :3]
    K, R = scipy.linalg.rq(M)
    S = np.diag(np.sign(np.diag(K)))  # make the diagonal of K positive; S @ S = I keeps K R unchanged
    K, R = K @ S, S @ R
    scale = K[2, 2]
    t = np.linalg.solve(K, P[:, 3])
    return K / scale, R, t


def read_projection_matrix(path: Path) -> np.ndarray:
    path = Path(path)
    try:
        with warnings.catch_warnings():  # an empty file warns, then fails the shape check below
            warnings.simplefilter("ignore", UserWarning)
            P = np.loadtxt(path, ndmin=2)
    except (ValueError, OSError) as exc:
        raise CalibrationError(f"{path}: not a text matrix ({exc})") from None
    if P.size == 12 and P.shape != (3, 4):
        P = P.reshape(3, 4)
    if P.shape != (3, 4):
        raise CalibrationError(f"{path}: a projection matrix must be 3x4, got shape {P.shape}")
    return P


def read_projection_folder(folder: Path) -> list[Camera]:
    """Read ``<cam>.txt`` 3×4 projection matrices (one per camera, sorted by name)."""
    folder = Path(folder)
    files = sorted(folder.glob("*.txt"))
    if not files:
        raise CalibrationError(f"{folder}: no <camera>.txt projection matrices")
    cams = []
    for f in files:
        try:
            K, R, t = decompose_projection(read_projection_matrix(f))
        except CalibrationError as exc:
            msg = str(exc)
            raise CalibrationError(msg if msg.startswith(str(f)) else f"{f}: {msg}") from None
        cams.append(_camera(f.stem, K, None, R, t, None, f))
    return cams


def write_projection_folder(cameras: list[Camera], folder: Path) -> None:
    """Write one ``<cam>.txt`` 3×4 projection matrix per camera (distortion is dropped: this format has none)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for c in cameras:
        if c.has_distortion:
            raise CalibrationError(f"camera {c.name}: projection matrices cannot store lens distortion")
        np.savetxt(folder / f"{c.name}.txt", c.P, fmt="%.12g")


# --- OpenCV FileStorage, one file per camera ---------------------------------------------------------------
def read_opencv_camera(path: Path) -> Camera:
    path = Path(path)
    fs = _open_fs(path)
    K = _fs_mat(fs, "CameraMatrix", path, ((3, 3),))
    dist = _fs_mat(fs, "DistortionCoeffs", path, ((4,), (5,), (8,)), required=False)
    R = _rotation(_fs_mat(fs, "Rotation", path, ((3,), (3, 3))))
    t = _fs_mat(fs, "Translation", path, ((3,),))
    size_node = _fs_mat(fs, "ImageSize", path, ((2,),), required=False)
    size = tuple(size_node) if size_node is not None else None  # Camera checks and rounds them
    return _camera(path.stem, K, dist, R, t, size, path)


def read_opencv_folder(folder: Path) -> list[Camera]:
    folder = Path(folder)
    files = sorted(f for f in folder.iterdir() if f.suffix.lower() in _FS_SUFFIXES)
    if not files:
        raise CalibrationError(f"{folder}: no per-camera OpenCV calibration files (.yml/.yaml/.xml)")
    return [read_opencv_camera(f) for f in files]


def write_opencv_folder(cameras: list[Camera], folder: Path, suffix: str = ".yml") -> None:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for c in cameras:
        fs = cv2.FileStorage(str(folder / f"{c.name}{suffix}"), cv2.FILE_STORAGE_WRITE)
        _write_fs_mat(fs, "CameraMatrix", c.K)
        _write_fs_mat(fs, "DistortionCoeffs", c.dist[None, :])
        _write_fs_mat(fs, "Rotation", cv2.Rodrigues(c.R)[0])
        _write_fs_mat(fs, "Translation", c.t[:, None])
        if c.size is not None:
            _write_fs_mat(fs, "ImageSize", np.array([[c.size[0], c.size[1]]], dtype=float))
        fs.release()


# --- Pose2Sim / aniposelib TOML ---------------------------------------------------------------------------------
def read_toml(path: Path) -> list[Camera]:
    """Read a Pose2Sim / aniposelib ``calibration.toml``."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CalibrationError(f"{path}: not a readable TOML file ({exc})") from None
    cams = []
    for key, sec in data.items():
        if key == "metadata" or not isinstance(sec, dict):
            continue
        for req in ("matrix", "rotation", "translation"):
            if req not in sec:
                raise CalibrationError(f"{path}: [{key}] is missing key '{req}'")
        if sec.get("fisheye", False):
            raise CalibrationError(f"{path}: [{key}] is a fisheye camera, which hullpose does not support")
        try:
            K = np.array(sec["matrix"], dtype=float)
            R = np.array(sec["rotation"], dtype=float)
            t = np.array(sec["translation"], dtype=float)
            dist = np.array(sec.get("distortions", []), dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: an integer beyond float range
            raise CalibrationError(f"{path}: [{key}] has a malformed matrix ({exc})") from None
        if K.shape != (3, 3):
            raise CalibrationError(f"{path}: [{key}] 'matrix' has shape {K.shape}, expected (3, 3)")
        if R.size not in (3, 9):
            raise CalibrationError(f"{path}: [{key}] 'rotation' has shape {R.shape}, expected (3,) or (3, 3)")
        if t.size != 3:
            raise CalibrationError(f"{path}: [{key}] 'translation' has shape {t.shape}, expected (3,)")
        size = sec.get("size")
        cams.append(_camera(str(sec.get("name", key)), K, dist, _rotation(R), t, size, path))
    if not cams:
        raise CalibrationError(f"{path}: no camera sections")
    return cams


def _toml_list(a) -> str:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return "[ " + ", ".join(repr(float(v)) for v in a) + ",]"
    return "[ " + ", ".join(_toml_list(r) for r in a) + ",]"


def write_toml(cameras: list[Camera], path: Path) -> None:
    """Write a Pose2Sim / aniposelib ``calibration.toml``."""
    lines = []
    for i, c in enumerate(cameras):
        lines += [f"[cam_{i + 1:02d}]", f'name = "{c.name}"']
        if c.size is not None:
            lines.append(f"size = {_toml_list(c.size)}")
        lines += [
            f"matrix = {_toml_list(c.K)}",
            f"distortions = {_toml_list(c.dist[:5] if not np.any(c.dist[5:]) else c.dist)}",
            f"rotation = {_toml_list(cv2.Rodrigues(c.R)[0].ravel())}",
            f"translation = {_toml_list(c.t)}",
            "fisheye = false",
            "",
        ]
    lines += ["[metadata]", "adjusted = false", "error = 0.0", ""]
    Path(path).parent.mkdir(parents=True, exist_ok=True)  # as the other writers create their folder
    Path(path).write_text("\n".join(lines))


# --- auto-detection ---------------------------------------------------------------------------------------
def detect_format(folder: Path) -> tuple[str, Callable[[], list[Camera]]]:
    """Find the calibration of a capture folder: its format name and a reader for it."""
    folder = Path(folder)
    if (folder / "intri.yml").exists() or (folder / "extri.yml").exists():
        return "easymocap", lambda: read_easymocap(folder / "intri.yml", folder / "extri.yml")
    tomls = sorted(folder.glob("*.toml"))
    tomls = [t for t in tomls if t.name != "pyproject.toml"]
    if tomls:
        path = folder / "calibration.toml" if (folder / "calibration.toml").exists() else tomls[0]
        return "toml", lambda: read_toml(path)
    calib = folder / "calibration"
    if calib.is_dir():
        if any(calib.glob("*.txt")):
            return "projection", lambda: read_projection_folder(calib)
        if any(f.suffix.lower() in _FS_SUFFIXES for f in calib.iterdir()):
            return "opencv", lambda: read_opencv_folder(calib)
    raise CalibrationError(
        f"{folder}: no calibration found (expected intri.yml + extri.yml, calibration.toml, "
        "or calibration/<cam>.txt|yml)"
    )


def load_calibration(folder: Path, *, up: str = "+z", units: str = "m") -> tuple[str, CameraGroup]:
    """Load the calibration of a capture folder, auto-detecting its format.

    Returns the format name and the cameras as a :class:`CameraGroup`.
    """
    fmt, reader = detect_format(folder)
    cams = reader()
    try:
        return fmt, CameraGroup(cams, up=up, units=units)
    except (HullposeError, ValueError) as exc:
        raise CalibrationError(f"{folder}: {exc}") from None


def save_calibration(group: CameraGroup, folder: Path, fmt: str = "easymocap") -> None:
    """Write a camera group in one of :data:`FORMATS` into a capture folder."""
    folder = Path(folder)
    if fmt == "easymocap":
        write_easymocap(group.cameras, folder)
    elif fmt == "projection":
        write_projection_folder(group.cameras, folder / "calibration")
    elif fmt == "opencv":
        write_opencv_folder(group.cameras, folder / "calibration")
    elif fmt == "toml":
        write_toml(group.cameras, folder / "calibration.toml")
    else:
        raise ValueError(f"unknown calibration format {fmt!r}; expected one of {FORMATS}")
