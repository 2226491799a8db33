"""``hullpose view``: the page is self-contained, and headless Chromium runs it without errors and draws
the skeleton of the frame the address asks for."""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest
from headless_chromium import Browser, find_chromium

from hullpose.cli import EXIT_OK, main
from hullpose.io.runlog import header_line
from hullpose.view import PLACEHOLDER, build_scene, capture_of, viewer_html


@pytest.fixture(scope="module")
def result(synthetic_capture, tmp_path_factory):
    """A result folder of the session capture: its ground truth as keypoints, and a log header naming it."""
    out = tmp_path_factory.mktemp("view") / "result"
    out.mkdir()
    gt = json.loads((synthetic_capture / "gt" / "keypoints3d.json").read_text())
    gt["frames"] = [{"frame": f["frame"], "keypoints3d": [[*p, 0.9] for p in f["keypoints3d"]]} for f in gt["frames"]]
    gt["frames"][1]["keypoints3d"][6] = [None, None, None, 0.0]  # a missing left hand
    (out / "keypoints3d.json").write_text(json.dumps(gt))
    (out / "log.jsonl").write_text(header_line({"capture": str(synthetic_capture.resolve()), "up": "+z", "units": "m", "options": {}}))
    return out


@pytest.fixture(scope="module")
def page(result, synthetic_capture, tmp_path_factory):
    path = tmp_path_factory.mktemp("page") / "viewer.html"
    assert main(["view", str(result), "-o", str(path), "--hull", "--grid-height", "48"]) == EXIT_OK
    return path


def test_the_page_is_one_offline_file(page, synthetic_capture):
    html = page.read_text()
    assert PLACEHOLDER not in html
    assert not re.search(r"(src|href)\s*=|https?://|@import|fetch\(|XMLHttpRequest", html)  # nothing loaded from elsewhere
    scene = json.loads(re.search(r'<script id="scene" type="application/json">(.*?)</script>', html, re.S).group(1))
    assert scene["frames"] == [0, 1, 2] and len(scene["cameras"]) == 4 and all(scene["hull"])
    assert scene["keypoints"][1][6] is None and scene["confidence"][1][6] == 0
    assert page.stat().st_size < 2_000_000


def test_capture_of_reads_the_log_header(result, synthetic_capture, tmp_path):
    assert capture_of(result) == synthetic_capture.resolve()
    assert capture_of(tmp_path) is None
    scene = build_scene(result)  # no capture: no cameras, no hull
    assert scene["cameras"] == [] and scene["hull"] == []


def test_the_cameras_a_run_left_out_are_left_out_of_the_page(result, synthetic_capture, tmp_path):
    out = tmp_path / "result"
    out.mkdir()
    (out / "keypoints3d.json").write_text((result / "keypoints3d.json").read_text())
    run = {"capture": str(synthetic_capture.resolve()), "up": "+z", "units": "m", "options": {}, "cameras_left_out": ["02"]}
    (out / "log.jsonl").write_text(header_line(run))
    scene = build_scene(out, capture_of(out))
    assert [c["name"] for c in scene["cameras"]] == ["01", "03", "04"]


def _screenshot_array(path) -> np.ndarray:
    img = cv2.imread(str(path))
    assert img is not None
    return img[:-60].astype(int)  # above the control bar, whose label changes with the frame too


@pytest.fixture(scope="module")
def browser():
    exe = find_chromium()
    if exe is None:
        pytest.skip("no Chromium on this machine (.ci/run installs Debian's chromium when it can)")
    with Browser(exe) as b:
        yield b


def test_chromium_draws_the_frames_without_errors(browser, page, tmp_path):
    shots = {}
    for frame in (0, 2):
        browser.open("about:blank")  # a fresh load each time, not a change of the address's # part
        browser.open(page.as_uri() + f"#frame={frame}")
        assert browser.evaluate("document.body.dataset.drawn") == str(frame)
        shots[frame] = _screenshot_array(browser.screenshot(tmp_path / f"frame{frame}.png"))
    assert browser.errors() == [] and browser.evaluate("window.hullposeErrors") == []
    first = shots[0]
    background = np.median(first.reshape(-1, 3), axis=0)
    drawn = np.abs(first - background).sum(axis=-1) > 30
    assert drawn.mean() > 0.01, "the page is blank"
    colours = {tuple(c) for c in first[drawn][::7] // 16}
    assert len(colours) > 20
    changed = np.abs(shots[2] - first).sum(axis=-1) > 30
    assert changed.sum() > 200, "the picture does not change with the frame"
    browser.evaluate("location.hash = '#frame=1'")
    browser.evaluate("new Promise(r => setTimeout(r, 100))")
    assert browser.evaluate("document.body.dataset.drawn") == "1"  # the page follows the address


def test_chromium_reports_a_broken_page(browser, page, tmp_path):
    broken = tmp_path / "broken.html"
    broken.write_text(page.read_text().replace("const nFrames = S.frames.length;", "const nFrames = S.nothing.length;"))
    browser.open(broken.as_uri())
    assert browser.evaluate("window.hullposeErrors.length") == 1
    assert browser.errors(), "an uncaught exception must be seen"
    assert browser.evaluate("document.body.dataset.drawn") is None
