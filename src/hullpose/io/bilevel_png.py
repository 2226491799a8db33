"""A fast decoder for bilevel (1-bit greyscale) PNG silhouettes, straight to a boolean mask.

Masks are usually stored as 1-bit PNGs (a 1600x1200 silhouette inflates to 240 kB of packed bits).
``cv2.imread`` + ``> 127`` expands every bit to a byte through libpng, then thresholds it: 3.2 ms a walk
mask (median), the largest single item of a frame. Here the packed rows are inflated with :mod:`zlib`,
unfiltered in a compiled loop and unpacked with :func:`numpy.unpackbits` (0.56 ms), which gives the same
pixels as ``cv2.imread(path, IMREAD_GRAYSCALE) > 127``.
Any file this path does not handle exactly (other bit depths or colour types, interlacing, chunks that
could change the grey values, a bad checksum, a short or damaged stream) returns None, and the caller
decodes it with OpenCV, so errors and unusual files behave as before.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from numba import njit

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Ancillary chunks that do not change a greyscale image's decoded values (text, time, pixel size).
_HARMLESS = frozenset({b"tEXt", b"zTXt", b"iTXt", b"tIME", b"pHYs"})


def decode_bilevel_png(data: bytes) -> np.ndarray | None:
    """The boolean (H, W) mask of a 1-bit greyscale, non-interlaced PNG (True: white), or None if ``data``
    is anything else (see the module docstring)."""
    if not data.startswith(_SIGNATURE):
        return None
    pos, header, idat = len(_SIGNATURE), None, []
    while True:
        if pos + 12 > len(data):
            return None
        length, kind = struct.unpack_from(">I4s", data, pos)
        end = pos + 8 + length
        if end + 4 > len(data) or zlib.crc32(data[pos + 4 : end]) != struct.unpack_from(">I", data, end)[0]:
            return None
        body = data[pos + 8 : end]
        if header is None:
            if kind != b"IHDR" or length != 13:
                return None
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        elif kind not in _HARMLESS:
            return None
        pos = end + 4
    width, height, depth, colour, compression, filtering, interlace = header
    if (depth, colour, compression, filtering, interlace) != (1, 0, 0, 0, 0) or width == 0 or height == 0:
        return None
    stride = (width + 7) // 8
    try:
        inflater = zlib.decompressobj()
        raw = inflater.decompress(b"".join(idat), height * (stride + 1))
    except zlib.error:
        return None
    if len(raw) != height * (stride + 1):
        return None
    rows = np.frombuffer(raw, np.uint8).reshape(height, stride + 1)
    packed = np.empty((height, stride), np.uint8)
    if not _unfilter(rows, packed):
        return None
    return np.unpackbits(packed, axis=1, count=width).view(bool)


@njit(cache=True, nogil=True)
def _unfilter(rows: np.ndarray, out: np.ndarray) -> bool:  # pragma: no cover - numba
    """Undo the PNG row filters (one byte per pixel group, as for every bit depth below 8) into ``out``;
    False on an unknown filter type."""
    h, n = out.shape
    for y in range(h):
        f = rows[y, 0]
        for x in range(n):
            v = np.int32(rows[y, x + 1])
            a = np.int32(out[y, x - 1]) if x > 0 else 0
            b = np.int32(out[y - 1, x]) if y > 0 else 0
            if f == 0:
                pass
            elif f == 1:
                v += a
            elif f == 2:
                v += b
            elif f == 3:
                v += (a + b) >> 1
            elif f == 4:
                c = np.int32(out[y - 1, x - 1]) if x > 0 and y > 0 else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                v += a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            else:
                return False
            out[y, x] = v & 255
    return True
