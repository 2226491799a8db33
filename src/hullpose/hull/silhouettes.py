"""Silhouettes: given masks, background subtraction against a clean plate, or an adaptive video model.

Background subtraction follows the brightness/chromaticity split of Horprasert, Harwood & Davis (1999):
each pixel's colour ``I`` is compared with the plate's ``B`` as a brightness ratio ``a = I.B / |B|^2`` and a
chromaticity distortion ``|I - a B|``. A cast shadow darkens the floor (``a < 1``) but keeps its colour
direction (small distortion), so it stays background; a person changes the colour direction or the
brightness a lot. A global gain (camera auto-exposure) is estimated first and divided out.

Silhouettes made from images also say where the camera is unsure (:func:`subtract_confident`,
:meth:`AdaptiveBackground.apply_confident`): a visual hull is an intersection, so those pixels are left
for the other cameras to decide (:func:`hullpose.hull.carving.carve_fused`) rather than carved.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np
from numba import njit, prange


@dataclass(frozen=True)
class SubtractionParams:
    """Thresholds of :func:`subtract_background` (colours are 0-255 per channel)."""

    #: Colour-direction change (radians between the RGB vectors of image and plate) above which a pixel
    #: is foreground; shadows and gain changes keep the direction.
    chroma_angle: float = 0.06
    #: Brightness ratio below which a pixel is too dark to be a shadow (foreground).
    shadow_min_brightness: float = 0.4
    #: Brightness ratio above which a pixel is foreground (brighter than the plate).
    max_brightness: float = 1.3
    #: Absolute colour difference (grey levels, summed over channels) under which a pixel is background.
    noise_floor: float = 30.0
    #: Gaussian blur sigma (pixels) applied to image and plate against sensor noise.
    blur_sigma: float = 0.0
    #: Radius (pixels) of the morphological opening / closing.
    morph_radius: int = 1
    #: Pixels peeled off the silhouette's boundary: mixed pixels (anti-aliasing, defocus, JPEG ringing)
    #: change colour even when the person covers less than half of them, so the changed region is one
    #: pixel too wide; measured on the shared RGB captures, 1 pixel raises IoU by 0.5-2.5 points.
    boundary_erode: int = 1
    #: Connected components smaller than this share of the largest one are dropped.
    min_component_fraction: float = 0.02
    #: Fill holes enclosed by the silhouette that are smaller than this share of its area.
    max_hole_fraction: float = 0.01
    #: A pixel whose colour differs from the plate by more than this many times the image's own noise
    #: level (the median difference, which background pixels dominate) is not confidently background,
    #: even when it passes as a shadow or as noise: :func:`subtract_confident`'s loose silhouette.
    weak_noise_factor: float = 3.0


Rect = tuple[int, int, int, int]  # x, y, width, height (pixels), as cv2.boundingRect; (0, 0, 0, 0) if empty


def bounding_rect(mask: np.ndarray) -> Rect:
    """The silhouette's bounding rectangle. It scans the whole image (0.3 ms at 1600x1200), so the
    pipeline computes it once per mask and hands it on: hole filling, closings and the bounding box
    only change or read pixels inside it."""
    return cv2.boundingRect(np.ascontiguousarray(mask, bool).view(np.uint8))


def binarize_mask(mask: np.ndarray, threshold: int = 127) -> np.ndarray:
    """A given mask (uint8 or bool, (H, W) or (H, W, C)) as a boolean silhouette (person = True)."""
    m = np.asarray(mask)
    if m.ndim == 3:
        m = m.max(axis=2)
    if m.dtype == bool:
        return m.copy()
    return m > threshold


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def clean_silhouette(fg: np.ndarray, params: SubtractionParams = SubtractionParams()) -> np.ndarray:
    """Morphological opening and closing, removal of small components and small holes."""
    m = fg.astype(np.uint8)
    if params.morph_radius > 0:
        k = _disk(params.morph_radius)
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, k)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    if params.boundary_erode > 0:
        m = cv2.erode(m, _disk(params.boundary_erode))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n <= 1:
        return np.zeros(fg.shape, bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.zeros(n, bool)
    keep[1:] = areas >= params.min_component_fraction * areas.max()
    out = keep[labels]
    # fill small enclosed holes (noise inside the body), keep large ones (e.g. between arm and torso)
    return fill_small_holes(out, params.max_hole_fraction)


def fill_small_holes(mask: np.ndarray, max_fraction: float, rect: Rect | None = None) -> np.ndarray:
    """Fill the background regions enclosed by the silhouette that are smaller than ``max_fraction``
    of its area (4-connected background; regions touching the image border are never holes).

    A one-pixel hole in one camera's mask carves a tunnel through the whole visual hull along that
    camera's ray, which the thinning must then keep as a loop; real gaps (between an arm and the
    torso) are far larger than mask noise.

    Returns ``mask`` itself (as bool) when nothing is filled, else a new array.
    """
    out = np.asarray(mask, bool)
    # Only the silhouette's bounding rectangle is labelled, inside a one-pixel frame of background: every
    # background pixel outside the rectangle reaches the image border (the rows above / below and the
    # columns left / right of it are all background), so a hole lies inside the rectangle, and a background
    # region of the rectangle is enclosed exactly when it is not connected to that frame. (A rectangle side
    # on the image border: a region touching it joins the frame too, and touches the border in the image.)
    # The person covers a few percent of a studio frame: on the 8 masks (1600x1200) of a shared capture's
    # frame this takes 11 ms instead of 95 ms. The areas come from a bincount of the labels: OpenCV's
    # connectedComponentsWithStats costs ~0.8 ms more per mask than connectedComponents (same labels).
    out = np.ascontiguousarray(out)
    x, y, w, h = bounding_rect(out) if rect is None else rect
    if w == 0 or h == 0:
        return out  # no silhouette: all background touches the border
    crop = out[y : y + h, x : x + w]
    bg = np.ones((h + 2, w + 2), np.uint8)
    np.logical_not(crop, out=bg[1:-1, 1:-1].view(bool))
    n, labels = cv2.connectedComponents(bg, connectivity=4)
    if n <= 2:
        return out  # the only background region is the frame's: no hole
    area = _label_areas(labels, n)
    small_hole = area <= max_fraction * cv2.countNonZero(crop.view(np.uint8))
    small_hole[0] = False  # label 0: the silhouette itself
    small_hole[labels[0, 0]] = False  # the frame and whatever background reaches it
    if small_hole.any():
        out = out.copy()
        out[y : y + h, x : x + w] |= small_hole[labels[1:-1, 1:-1]]
    return out


@njit(cache=True, nogil=True)
def _label_areas(labels: np.ndarray, n: int) -> np.ndarray:  # pragma: no cover - numba
    """Pixels per label of a label image with labels 0..n-1, as ``np.bincount``: two interleaved counts,
    so that runs of one label do not wait on one counter (0.39 -> 0.15 ms on a walk silhouette's rectangle)."""
    even, odd = np.zeros(n, np.int64), np.zeros(n, np.int64)
    flat = labels.ravel()
    m = flat.size
    for k in range(0, m - 1, 2):
        even[flat[k]] += 1
        odd[flat[k + 1]] += 1
    if m % 2:
        even[flat[m - 1]] += 1
    return even + odd


def _crop(mask: np.ndarray, pad: int, rect: Rect | None = None) -> np.ndarray | None:
    """The silhouette's bounding rectangle with ``pad`` pixels of background around it (uint8), or None."""
    m = np.asarray(mask, bool)
    x, y, w, h = bounding_rect(m) if rect is None else rect
    if w == 0 or h == 0:
        return None
    crop = np.zeros((h + 2 * pad, w + 2 * pad), np.uint8)
    crop[pad:-pad, pad:-pad] = m[y : y + h, x : x + w]
    return crop


def _close_within(mask: np.ndarray, pad: int, closing: Callable[[np.ndarray], np.ndarray], rect: Rect | None = None) -> np.ndarray:
    """``mask`` (a new bool array) with a closing added that is computed on its bounding rectangle only.

    ``closing`` maps the rectangle's crop, padded with ``pad`` pixels of background (more than the
    structuring element reaches), to its closing (uint8 0/1); a closing never leaves the rectangle.
    """
    m = np.ascontiguousarray(mask, bool)
    x, y, w, h = bounding_rect(m) if rect is None else rect
    crop = _crop(m, pad, (x, y, w, h))
    if crop is None:
        return m.copy()
    closed = closing(crop)[pad:-pad, pad:-pad].view(bool)
    # outside its bounding rectangle the mask is all background: a zeroed array (pages mapped lazily)
    # instead of a full copy saves ~0.6 ms on 8 masks of 1600x1200
    out = np.zeros(m.shape, bool)
    np.logical_or(m[y : y + h, x : x + w], closed, out=out[y : y + h, x : x + w])
    return out


def close_gaps(mask: np.ndarray, radius: int, rect: Rect | None = None) -> np.ndarray:
    """Morphological closing with a disk of ``radius`` pixels, computed on the silhouette's bounding box only.

    Closes cracks narrower than about ``2 * radius`` pixels (e.g. a sliver of background between two
    overlapping limbs): carved through the hull, each such crack becomes a thin cut that the
    topology-preserving thinning must keep as a loop.
    """
    if radius <= 0:
        return np.array(mask, bool)
    return _close_within(mask, radius + 1, lambda crop: cv2.morphologyEx(crop, cv2.MORPH_CLOSE, _disk(radius)), rect)


def close_gaps_crop(mask: np.ndarray, radius: int, rect: Rect | None = None) -> tuple[np.ndarray, Rect]:
    """:func:`close_gaps` inside the silhouette's bounding rectangle only: (the closed rectangle as uint8 0/1,
    the rectangle). Outside it the closed mask is background, so no full-size array is made."""
    m = np.ascontiguousarray(mask, bool)
    x, y, w, h = bounding_rect(m) if rect is None else rect
    if w == 0 or h == 0:
        return np.zeros((0, 0), np.uint8), (0, 0, 0, 0)
    inside = m[y : y + h, x : x + w].view(np.uint8)
    if radius <= 0:
        return inside.copy(), (x, y, w, h)
    pad = radius + 1
    crop = _crop(m, pad, (x, y, w, h))
    closed = cv2.morphologyEx(crop, cv2.MORPH_CLOSE, _disk(radius))[pad:-pad, pad:-pad]
    return np.bitwise_or(closed, inside), (x, y, w, h)


#: Most pixels one connected spot of change counts for in :func:`boundary_roughness`.
SPOT_PIXELS = 2


def boundary_roughness(mask: np.ndarray, rect: Rect | None = None, above: float | None = None) -> float:
    """How bitten a silhouette's outline is: the pixels that a 1-pixel opening and closing changes, each
    connected spot of them counted for at most :data:`SPOT_PIXELS`, per boundary pixel (0 for no silhouette).

    A rendered or well-segmented outline is smooth at the pixel scale, with a few small bites at fingers
    and creases. Noisy segmentation bites into and bulges out of the whole outline, spot after spot. A
    gap of a pixel or two between a hanging arm and the torso, or a limb two pixels thin, is one long
    spot: counted in full it made small clean images look ragged (a body 150-250 px tall, its arms by
    its sides), so a spot counts as one bite. ``python benchmarks/bench_ragged.py [--synthetic]`` measures
    clean and noisy masks.

    ``above``: only whether the roughness exceeds this matters. The changed pixels' share, spots
    uncounted, is then returned when it is already no more than ``above`` (it bounds the roughness from
    above), which spares labelling the spots of most clean masks.
    """
    crop = _crop(mask, 2, rect)
    if crop is None:
        return 0.0
    ring = cv2.subtract(crop, cv2.erode(crop, np.ones((3, 3), np.uint8)))
    n_boundary = max(cv2.countNonZero(ring), 1)
    k = _disk(1)
    smooth = cv2.morphologyEx(cv2.morphologyEx(crop, cv2.MORPH_OPEN, k), cv2.MORPH_CLOSE, k)
    changed = cv2.bitwise_and(cv2.absdiff(smooth, crop), cv2.dilate(ring, np.ones((3, 3), np.uint8)))
    plain = cv2.countNonZero(changed) / n_boundary
    if above is not None and plain <= above:
        return plain
    return _spot_capped_count(changed) / n_boundary


def _spot_capped_count(changed: np.ndarray) -> float:
    """The nonzero pixels of ``changed`` (uint8), each 8-connected spot counted for at most :data:`SPOT_PIXELS`.

    Spot sizes are counted over the few nonzero pixels only: OpenCV's labelling with statistics scans
    the whole crop again (0.9 ms on a 1600x1200 capture's mask, against 0.2 ms for this).
    """
    points = cv2.findNonZero(changed)
    if points is None:
        return 0.0
    n, labels = cv2.connectedComponents(changed, connectivity=8)
    xy = points.reshape(-1, 2)
    areas = np.bincount(labels[xy[:, 1], xy[:, 0]], minlength=n)[1:]
    return float(np.minimum(areas, SPOT_PIXELS).sum())


def _closed(crop: np.ndarray, radius: int) -> np.ndarray:
    """The closing (uint8 0/1) of a padded crop by an octagon of inradius ``radius`` (circumradius 1.12
    ``radius``), grown one pixel at a time by alternating 3x3 crosses and squares.

    An octagon is near enough a disk for closing noise, and fast: 0.8 ms for ``radius`` 10 on a 660x360
    crop, against 2.0 ms for an elliptic 21x21 kernel and 3.0 ms for two exact distance transforms.
    The crop's padding must exceed the circumradius.
    """
    cross, square = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)), np.ones((3, 3), np.uint8)
    out = crop
    for i in range(radius):
        out = cv2.dilate(out, square if i % 2 else cross)
    for i in range(radius):
        out = cv2.erode(out, square if i % 2 else cross)
    return out


def _octagon_pad(radius: int) -> int:
    """Padding a crop needs for :func:`_closed` with ``radius``: beyond the octagon's circumradius."""
    return int(np.ceil(1.12 * radius)) + 1


def notch_radii(mask: np.ndarray, max_radius: int = 16, rect: Rect | None = None) -> np.ndarray:
    """Half-widths (pixels) of a silhouette's notches: the background regions that a closing with an
    octagon of inradius ``max_radius`` (see :func:`_closed`) fills, each measured by its largest distance
    to the silhouette (regions of fewer than 3 pixels are left out). A closing of radius ``r`` fills the
    notches of half-width below ``r``. ``rect``: the silhouette's bounding rectangle, if known.
    """
    crop = _crop(mask, _octagon_pad(max_radius), rect)
    if crop is None:
        return np.zeros(0)
    notches = cv2.subtract(_closed(crop, max_radius), crop)
    n, labels = cv2.connectedComponents(notches, connectivity=8)
    if n <= 1:
        return np.zeros(0)
    dist = cv2.distanceTransform(1 - crop, cv2.DIST_L2, cv2.DIST_MASK_5)
    inside = labels > 0
    lab = labels[inside]
    widest = np.zeros(n)
    np.maximum.at(widest, lab, dist[inside])
    area = np.bincount(lab, minlength=n)
    return widest[1:][area[1:] >= 3]


@dataclass(frozen=True)
class RaggedParams:
    """When and how much :func:`close_ragged` closes a frame's silhouettes."""

    #: A mask whose :func:`boundary_roughness` exceeds this is ragged: the geometric middle of the clean
    #: masks' largest (0.038, the real dancer's; the capsule body's in images of 320x240 to 640x480: 0.028)
    #: and dance_noisy's smallest (0.081). 0 disables the closing.
    roughness: float = 0.055
    #: Ragged masks are closed with a radius of this percentile of their notches' half-widths.
    notch_percentile: float = 98.0
    #: Largest closing radius (pixels) considered.
    max_radius: int = 16
    #: Largest closing radius as a share of the ragged silhouettes' (median) longest side. Where a body is
    #: a few hundred pixels tall its noise makes few notches, and the real gaps between its limbs take
    #: the notches' high percentile (a capsule body 250-300 px tall: 8-11 px): a closing that wide merges
    #: arms and legs into the trunk. dance_noisy's closings, 9-13 px on silhouettes of 530-740 px, stay within it.
    max_relative_radius: float = 0.02
    #: The notches are measured on at most this many of the ragged masks.
    sample_masks: int = 4
    #: Silhouettes whose bounding rectangle is smaller than this (longest side, pixels) are never judged:
    #: there a limb is a pixel or two wide and the pixel grid alone makes a smooth outline rough.
    min_size: int = 150


def close_ragged(
    masks: list[np.ndarray],
    params: RaggedParams = RaggedParams(),
    per_mask: Callable[[Callable[[int], object], int], list] | None = None,
    rects: list[Rect] | None = None,
) -> tuple[list[np.ndarray], list[int]]:
    """Close the ragged silhouettes of one frame; returns the masks and the radius (pixels) each was
    closed with (0: left as it was).

    The visual hull is the intersection of all cameras' silhouettes, so a notch in any one mask carves
    a slot into the hull, and the slots' ridges become loops and false branches of the skeleton (the
    bulges are harmless: the other cameras carve them). On ragged masks nearly every notch must close:
    the radius is a high percentile of the notches' half-widths, pooled over the frame's ragged masks,
    so it follows the noise's own scale (9-13 px on dance_noisy), up to a share of the silhouettes' size
    (:attr:`RaggedParams.max_relative_radius`). Smooth masks are left as they are: on them a closing
    that wide would also fill the real gaps between limbs held close together.

    ``per_mask(fn, n)`` computes ``[fn(i) for i in range(n)]``, e.g. over threads; ``rects``: the masks'
    bounding rectangles, if known (the closing stays inside them).
    """
    masks = list(masks)
    if per_mask is None:
        per_mask = lambda fn, n: [fn(i) for i in range(n)]  # noqa: E731
    untouched = [0] * len(masks)
    if params.roughness <= 0:
        return masks, untouched

    def judge(i: int) -> tuple[Rect, bool]:
        rect = bounding_rect(masks[i]) if rects is None else rects[i]
        return rect, max(rect[2:]) >= params.min_size and boundary_roughness(masks[i], rect, above=params.roughness) > params.roughness

    judged = per_mask(judge, len(masks))
    rects = [rect for rect, _ in judged]
    ragged = [i for i, (_, r) in enumerate(judged) if r]
    if not ragged:
        return masks, untouched
    # the notches of up to four of the ragged masks, spread over the ring: their pooled percentile is
    # within a pixel or two of all eight's on dance_noisy, at half the cost of measuring them all
    sample = ragged[:: max(1, len(ragged) // params.sample_masks)][: params.sample_masks]
    radii = np.concatenate(per_mask(lambda k: notch_radii(masks[sample[k]], params.max_radius, rects[sample[k]]), len(sample)))
    if len(radii) == 0:
        return masks, untouched
    size = float(np.median([max(rects[i][2:]) for i in ragged]))
    limit = min(params.max_radius, max(1, int(params.max_relative_radius * size)))
    radius = int(min(np.ceil(np.percentile(radii, params.notch_percentile)), limit))

    def close(i: int) -> np.ndarray:
        return _close_within(masks[i], _octagon_pad(radius), lambda crop: _closed(crop, radius), rects[i])

    closed = dict(zip(ragged, per_mask(lambda k: close(ragged[k]), len(ragged))))
    return [closed.get(i, m) for i, m in enumerate(masks)], [radius if i in closed else 0 for i in range(len(masks))]


def subtract_background(
    image: np.ndarray, plate: np.ndarray, params: SubtractionParams = SubtractionParams()
) -> np.ndarray:
    """Silhouette of whatever is in ``image`` but not in the clean ``plate``.

    Parameters
    ----------
    image, plate : (H, W, 3) uint8 ndarray
        The frame and the empty scene from the same camera (RGB).

    Returns
    -------
    (H, W) ndarray of bool
        True on the person; cast shadows and sensor noise are background.
    """
    if image.shape != plate.shape or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image {image.shape} and clean plate {plate.shape} must both be (H, W, 3)")
    I = np.ascontiguousarray(image)
    B = np.ascontiguousarray(plate)
    if params.blur_sigma > 0:
        I = cv2.GaussianBlur(I, (0, 0), params.blur_sigma)
        B = cv2.GaussianBlur(B, (0, 0), params.blur_sigma)
    gain, _ = _gain_and_noise(I, B)
    levels = _classify_levels(
        I, B, gain, np.sin(params.chroma_angle), params.shadow_min_brightness, params.max_brightness, params.noise_floor, params.noise_floor
    )
    return clean_silhouette(levels == _CONFIDENT, params)


def subtract_confident(
    image: np.ndarray, plate: np.ndarray, params: SubtractionParams = SubtractionParams()
) -> tuple[np.ndarray, np.ndarray]:
    """Two silhouettes against the clean plate: ``strict`` (confidently the person: the test of
    :func:`subtract_background`, same pixels) and ``loose`` (not confidently background).

    ``loose`` adds the pixels that changed by more than ``weak_noise_factor`` times the image's noise level
    but look like a shadow (darker, same colour direction) or a small change; of those, only the regions
    connected to the strict silhouette are kept (hysteresis thresholding, as in Canny's edge detector), so
    scattered noise and far shadows stay background. A person whose colour is close to the wall behind them
    (a light grey head against a light grey wall) is in ``loose`` there, not in ``strict``:
    :func:`hullpose.hull.carving.carve_fused` lets the other cameras decide those pixels.

    Returns two (H, W) bool arrays, ``strict`` inside ``loose``.
    """
    if image.shape != plate.shape or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image {image.shape} and clean plate {plate.shape} must both be (H, W, 3)")
    I, B = np.ascontiguousarray(image), np.ascontiguousarray(plate)
    if params.blur_sigma > 0:
        I = cv2.GaussianBlur(I, (0, 0), params.blur_sigma)
        B = cv2.GaussianBlur(B, (0, 0), params.blur_sigma)
    gain, noise = _gain_and_noise(I, B)
    weak = min(params.weak_noise_factor * noise, params.noise_floor)
    levels = _classify_levels(
        I, B, gain, np.sin(params.chroma_angle), params.shadow_min_brightness, params.max_brightness, params.noise_floor, weak
    )
    strict = clean_silhouette(levels == _CONFIDENT, params)
    return strict, hysteresis_silhouette(levels != _BACKGROUND, strict, params)


def hysteresis_silhouette(weak: np.ndarray, strict: np.ndarray, params: SubtractionParams = SubtractionParams()) -> np.ndarray:
    """The regions of ``weak | strict`` (after a 1-pixel opening of ``weak`` against isolated noise pixels, a
    closing, and the strict silhouette's ``boundary_erode``) that hold a strict pixel, with small enclosed
    holes filled: bool (H, W), ``strict`` inside.

    The erosion matters: without it every camera's loose outline is a mixed pixel or two wider than its
    strict one, and the hull, which lets one camera be unsure, grows by that much all round (hull IoU with
    the masks' hull 0.896 and 0.908 on raise_hands_rgb and wave_video, 0.913 and 0.924 with it), enough to
    lose a hand when the calibration is 2 px off (benchmarks/bench_calibration.py)."""
    k = _disk(max(params.morph_radius, 1))
    m = cv2.morphologyEx(np.ascontiguousarray(weak, bool).view(np.uint8), cv2.MORPH_OPEN, k)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    if params.boundary_erode > 0:  # mixed boundary pixels, as for the strict silhouette
        m = cv2.erode(m, _disk(params.boundary_erode))
    strict = np.ascontiguousarray(strict, bool)
    m |= strict.view(np.uint8)
    n, labels = cv2.connectedComponents(m, connectivity=8)
    keep = np.zeros(n, bool)
    keep[labels[strict]] = True
    keep[0] = False
    return fill_small_holes(keep[labels], params.max_hole_fraction)


def _gain_and_noise(I: np.ndarray, B: np.ndarray, step: int = 4) -> tuple[float, float]:
    """The global gain image/plate (auto-exposure: the median brightness ratio over the calmer half of a
    pixel subsample) and the image's noise level (the median absolute difference, grey levels summed
    over the channels, after the gain): most pixels of a studio frame are background."""
    i = I[::step, ::step].reshape(-1, 3).astype(np.float32)
    b = B[::step, ::step].reshape(-1, 3).astype(np.float32)
    diff = np.abs(i - b).sum(axis=1)
    calm = diff <= np.median(diff)
    if not calm.any():
        return 1.0, 0.0
    gain = float(np.median(i[calm].sum(axis=1) / np.maximum(b[calm].sum(axis=1), 1.0)))
    return gain, float(np.median(np.abs(i - gain * b).sum(axis=1)))


#: :func:`_classify_levels`' verdicts.
_BACKGROUND, _UNSURE, _CONFIDENT = 0, 1, 2


@njit(cache=True, parallel=True)
def _classify_levels(I, B, gain, sin_angle, min_alpha, max_alpha, noise_floor, weak_floor):  # pragma: no cover - numba
    """Per pixel against the plate: _BACKGROUND (differs by at most ``weak_floor``), _CONFIDENT (differs
    by more than ``noise_floor`` and is too dark or too bright for a shadow, or changed its colour
    direction), else _UNSURE (a shadow-like or small change)."""
    h, w = I.shape[0], I.shape[1]
    out = np.zeros((h, w), np.uint8)
    for y in prange(h):
        for x in range(w):
            i0, i1, i2 = float(I[y, x, 0]), float(I[y, x, 1]), float(I[y, x, 2])
            b0, b1, b2 = gain * B[y, x, 0], gain * B[y, x, 1], gain * B[y, x, 2]
            diff = abs(i0 - b0) + abs(i1 - b1) + abs(i2 - b2)
            if diff <= weak_floor:
                continue
            out[y, x] = _UNSURE
            if diff <= noise_floor:
                continue
            bb = max(b0 * b0 + b1 * b1 + b2 * b2, 1.0)
            alpha = (i0 * b0 + i1 * b1 + i2 * b2) / bb
            if alpha < min_alpha or alpha > max_alpha:
                out[y, x] = _CONFIDENT
                continue
            c0, c1, c2 = i0 - alpha * b0, i1 - alpha * b1, i2 - alpha * b2
            ii = max(i0 * i0 + i1 * i1 + i2 * i2, 1.0)
            if (c0 * c0 + c1 * c1 + c2 * c2) > sin_angle * sin_angle * ii:
                out[y, x] = _CONFIDENT
    return out


class AdaptiveBackground:
    """Fallback when a camera has no clean plate: OpenCV's MOG2 model learnt over the video itself.

    Shadows that MOG2 detects (value 127) are background.
    """

    def __init__(self, history: int = 200, var_threshold: float = 16.0, params: SubtractionParams = SubtractionParams()):
        self._model = cv2.createBackgroundSubtractorMOG2(history=history, varThreshold=var_threshold, detectShadows=True)
        self.params = params

    def learn(self, image: np.ndarray) -> None:
        self._model.apply(cv2.cvtColor(image, cv2.COLOR_RGB2BGR), learningRate=-1)

    def apply(self, image: np.ndarray) -> np.ndarray:
        return self.apply_confident(image)[0]

    def apply_confident(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``strict`` (MOG2's foreground) and ``loose`` (also what MOG2 calls shadow, where connected to the
        foreground: see :func:`hysteresis_silhouette`), as :func:`subtract_confident` returns them."""
        fg = self._model.apply(cv2.cvtColor(image, cv2.COLOR_RGB2BGR), learningRate=0)
        strict = clean_silhouette(fg == 255, self.params)
        return strict, hysteresis_silhouette(fg > 0, strict, self.params)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (1.0 when both are empty)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)
