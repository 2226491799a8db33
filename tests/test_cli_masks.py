"""``hullpose masks``: the silhouettes run would carve with, as PNGs per camera, and a contact sheet per frame."""

from __future__ import annotations

import cv2
import numpy as np

from conftest import CAPTURE_CAMERAS, CAPTURE_FRAMES, CAPTURE_SIZE
from hullpose.cli import EXIT_OK, main
from hullpose.io.capture import open_capture
from hullpose.pipeline import PipelineOptions, Reconstructor


def _png(path):
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, f"{path} was not written"
    return img


def test_masks_writes_what_run_carves_with(synthetic_capture, tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["masks", str(synthetic_capture), "-o", str(out), "--frames", "1:3", "--silhouettes", "subtract", "-q"]) == EXIT_OK
    rec = Reconstructor(open_capture(synthetic_capture), PipelineOptions(silhouettes="subtract"))
    cams = rec.capture.cameras.names
    for f in (1, 2):
        sil = rec.frame_silhouettes(f)
        for i, name in enumerate(cams):
            got = _png(out / name / f"{f:06d}.png")
            assert set(np.unique(got)) <= {0, 128, 255}
            np.testing.assert_array_equal(got == 255, sil.masks[i])
            np.testing.assert_array_equal(got > 0, sil.loose[i] | sil.masks[i])
        sheet = _png(out / "sheets" / f"{f:06d}.jpg")
        assert sheet.ndim == 3 and sheet.shape[1] >= CAPTURE_SIZE[0]
    assert not (out / cams[0] / "000000.png").exists()  # --frames 1:3


def test_masks_from_given_masks_are_the_masks(synthetic_capture, tmp_path):
    out = tmp_path / "m"
    assert main(["masks", str(synthetic_capture), "-o", str(out), "-q"]) == EXIT_OK
    cap = open_capture(synthetic_capture)
    for f in range(CAPTURE_FRAMES):
        for i, name in enumerate(cap.cameras.names):
            got = _png(out / name / f"{f:06d}.png")
            assert set(np.unique(got)) <= {0, 255}
            # the given mask, up to the small holes the pipeline fills
            assert ((got == 255) != cap.read_mask(i, f)).sum() <= 0.01 * cap.read_mask(i, f).sum()
    assert len(list((out / "sheets").iterdir())) == CAPTURE_FRAMES
    assert len([p for p in out.iterdir() if p.name != "sheets"]) == CAPTURE_CAMERAS


def test_info_names_the_silhouette_source(synthetic_capture, capsys):
    assert main(["info", str(synthetic_capture)]) == EXIT_OK
    assert "silhouettes  run uses given masks" in capsys.readouterr().out
