"""The bilevel PNG decoder: the same pixels as OpenCV for every row filter and width, None for what it does
not handle, and the capture reader falling back to OpenCV then."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from hullpose.errors import CaptureError
from hullpose.io.bilevel_png import decode_bilevel_png
from hullpose.io.capture import read_silhouette

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    return a if pa <= pb and pa <= pc else (b if pb <= pc else c)


def _filtered(packed: np.ndarray, filters: list[int]) -> bytes:
    """PNG scanlines of ``packed`` (H, stride) rows, row y filtered with ``filters[y]`` (bpp 1)."""
    out = bytearray()
    h, n = packed.shape
    for y in range(h):
        f = filters[y]
        out.append(f)
        for x in range(n):
            a = int(packed[y, x - 1]) if x else 0
            b = int(packed[y - 1, x]) if y else 0
            c = int(packed[y - 1, x - 1]) if x and y else 0
            pred = [0, a, b, (a + b) // 2, _paeth(a, b, c)][f] if f < 5 else 0
            out.append((int(packed[y, x]) - pred) & 255)
    return bytes(out)


def _png(
    mask: np.ndarray, filters: list[int] | None = None, *, depth: int = 1, interlace: int = 0, extra: bytes = b"", height: int | None = None
) -> bytes:
    """A 1-bit greyscale PNG of ``mask`` written by hand, with the given row filter types (``height``: the
    header's, if not the mask's)."""
    h, w = mask.shape
    packed = np.packbits(mask.astype(np.uint8), axis=1)
    rows = _filtered(packed, filters if filters is not None else [y % 5 for y in range(h)])
    ihdr = struct.pack(">IIBBBBB", w, h if height is None else height, depth, 0, 0, 0, interlace)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + extra + _chunk(b"IDAT", zlib.compress(rows)) + _chunk(b"IEND", b"")


def _random_mask(h: int, w: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    m = rng.random((h, w)) < 0.5
    m[h // 4 : h // 2, w // 5 : w // 2] = True  # runs of equal bytes, as in real silhouettes
    return m


@pytest.mark.parametrize("w", [1, 7, 8, 9, 37, 64])
def test_every_row_filter_decodes_to_the_mask(tmp_path, w):
    mask = _random_mask(23, w, w)
    data = _png(mask)  # rows filtered None, Sub, Up, Average, Paeth in turn
    got = decode_bilevel_png(data)
    assert got is not None and got.dtype == bool and got.shape == mask.shape
    np.testing.assert_array_equal(got, mask)
    path = tmp_path / "m.png"
    path.write_bytes(data)
    np.testing.assert_array_equal(got, cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127)


def test_same_pixels_as_opencv_for_pil_and_opencv_files(tmp_path):
    mask = _random_mask(61, 83, 1)
    pil, ocv = tmp_path / "pil.png", tmp_path / "ocv.png"
    Image.fromarray(mask).save(pil)  # mode "1": a bilevel PNG
    cv2.imwrite(str(ocv), mask.astype(np.uint8) * 255, [cv2.IMWRITE_PNG_BILEVEL, 1])
    for path in (pil, ocv):
        got = decode_bilevel_png(path.read_bytes())
        assert got is not None
        np.testing.assert_array_equal(got, mask)


@pytest.mark.parametrize(
    "why",
    ["8-bit", "interlaced", "unknown filter", "gamma chunk", "bad checksum", "truncated", "not a png", "short stream"],
)
def test_what_it_does_not_handle_exactly_is_refused(why):
    mask = _random_mask(16, 20, 2)
    data = {
        "8-bit": lambda: _png(mask, depth=8),
        "interlaced": lambda: _png(mask, interlace=1),
        "unknown filter": lambda: _png(mask, [0] * 15 + [5]),
        "gamma chunk": lambda: _png(mask, extra=_chunk(b"gAMA", struct.pack(">I", 45455))),
        "bad checksum": lambda: _png(mask)[:-20] + bytes([_png(mask)[-20] ^ 1]) + _png(mask)[-19:],
        "truncated": lambda: _png(mask)[:-30],
        "not a png": lambda: b"P4\n20 16\n" + bytes(40),
        "short stream": lambda: _png(mask[:8], height=16),
    }[why]()
    assert decode_bilevel_png(data) is None


def test_harmless_chunks_are_skipped():
    mask = _random_mask(10, 12, 3)
    got = decode_bilevel_png(_png(mask, extra=_chunk(b"tEXt", b"Software\x00test") + _chunk(b"pHYs", bytes(9))))
    np.testing.assert_array_equal(got, mask)


def test_read_silhouette_falls_back_to_opencv(tmp_path):
    grey = np.zeros((9, 11), np.uint8)
    grey[2:7, 3:9] = 200
    grey[0, 0] = 100  # below the threshold
    path = tmp_path / "m.png"
    cv2.imwrite(str(path), grey)  # 8-bit: OpenCV decodes it
    np.testing.assert_array_equal(read_silhouette(path), grey > 127)
    broken = tmp_path / "broken.png"
    broken.write_bytes(path.read_bytes()[:40])
    with pytest.raises(CaptureError, match="broken.png"):
        read_silhouette(broken)


@pytest.mark.skipif(not DATA.is_dir(), reason=f"shared data not found at {DATA}")
def test_shared_masks_decode_as_with_opencv():
    paths = sorted(DATA.glob("*/mask/*/000007.png"))
    assert paths
    for path in paths:
        mask = decode_bilevel_png(path.read_bytes())
        assert mask is not None, path  # the shared masks are bilevel PNGs: the fast path is taken
        np.testing.assert_array_equal(mask, cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127, err_msg=str(path))
