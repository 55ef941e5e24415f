"""Colour-blob detection with OpenCV: HSV thresholds, morphological closing, largest component.

The blob colours are the blob program's `colours_rgb` parameter (the abstraction library's;
nothing else in the robot's world may use those hues).
Shading in the renderer scales brightness (V) and specular highlights lower saturation, but the
hue stays put, so the threshold is a hue window around the target hue with generous floors on S
and V rather than an RGB box.

A camera frame is decoded and converted to HSV once, however many programs ask about it: the
last frame's results are cached by message identity, so the `blob` bindings and the
`blob_distance` pairs of one step share one decode.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from sas_pipe.programs.params import parameters_of

HUE_TOLERANCE = 10  # OpenCV hue units (0..179, i.e. 2 degrees each): +-20 degrees
MIN_SATURATION = 90  # of 255; the blob colours have saturation >= 0.89 * 255
MIN_VALUE = 40  # of 255; darker pixels have no reliable hue
CLOSE_KERNEL = np.ones((3, 3), np.uint8)  # bridges gaps of up to 2 px inside a blob
MIN_AREA_PX = 3  # smaller components are specks; a far handle is a 1-px-tall line of >= 3 px


@contextmanager
def opencv_single_threaded() -> Iterator[None]:
    """OpenCV on the calling thread only, for the block (its thread count is process-wide;
    restored after). On a 160x120 frame its thread pool costs more CPU than it saves (seed 0's
    log: 0.240 s CPU with OpenCV's default 2 threads, 0.232 s with 1, at load 14; measured with
    the featurize benchmark's --opencv-threads at 0d21728). Parallelism comes from the engine's
    workers, one log each."""
    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(before)


class ImageDecodeError(ValueError):
    """The image bytes are not a decodable image."""


@dataclass(frozen=True)
class Blob:
    """A blob in image-normalised units: h, w (bounding box / image size), x, y (centroid /
    image size, pixel i covering [i, i+1)), all in [0, 1]; area in pixels."""

    h: float
    w: float
    x: float
    y: float
    area_px: int
    bbox_px: tuple[int, int, int, int]  # x, y, width, height

    def as_dict(self) -> dict[str, float]:
        return {"h": self.h, "w": self.w, "x": self.x, "y": self.y}


def hue_of(rgb: tuple[float, float, float]) -> int:
    """The OpenCV hue (0..179) of an RGB colour in [0, 1]."""
    pixel = np.uint8([[[round(255 * c) for c in reversed(rgb)]]])  # BGR
    return int(cv2.cvtColor(pixel, cv2.COLOR_BGR2HSV)[0, 0, 0])


def colour_mask(hsv: np.ndarray, hue: int) -> np.ndarray:
    """uint8 mask (255 = inside) of pixels within HUE_TOLERANCE of `hue` (wrapping at 180)."""
    lo, hi = hue - HUE_TOLERANCE, hue + HUE_TOLERANCE
    mask = cv2.inRange(hsv, (max(lo, 0), MIN_SATURATION, MIN_VALUE),
                       (min(hi, 179), 255, 255))
    if lo < 0:
        mask |= cv2.inRange(hsv, (180 + lo, MIN_SATURATION, MIN_VALUE), (179, 255, 255))
    if hi > 179:
        mask |= cv2.inRange(hsv, (0, MIN_SATURATION, MIN_VALUE), (hi - 180, 255, 255))
    return mask


def close_mask(mask: np.ndarray) -> np.ndarray:
    """Morphological closing by a 3x3 square: joins the parts of a blob split by a thin
    occluder or a shading edge and fills pinholes, and leaves rectangles (and anything without
    gaps of <= 2 px) exactly as they are. An opening would also drop specks, but it erases
    1-px-thin structures, and at 2.4 m Spangle's handle is a single row of pixels."""
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, CLOSE_KERNEL)


def largest_blob(mask: np.ndarray) -> Blob | None:
    """The largest 8-connected component of `mask` after closing (of several as large, the
    first labelled), or None if none has at least MIN_AREA_PX pixels."""
    if not cv2.hasNonZero(mask):  # the colour is not in view (closing keeps an empty mask empty)
        return None
    mask = close_mask(mask)
    # Work inside the bounding box of what is set: labelling is the costly step.
    rx, ry, rw, rh = cv2.boundingRect(mask)
    if rw == 0:
        return None
    # One labelling gives every component's bounding box, area and centroid: its pixels' sums
    # of x and of y over its area, the moments' m10 / m00 and m01 / m00 (exact integer sums
    # in float64 either way, so the same bits)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(
        mask[ry:ry + rh, rx:rx + rw], connectivity=8)
    if n < 2:
        return None
    best = 1 if n == 2 else 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    bx, by, bw, bh, area = stats[best].tolist()
    if area < MIN_AREA_PX:
        return None
    mx, my = centroids[best].tolist()
    cx, cy = rx + mx, ry + my
    height, width = mask.shape
    return Blob(h=bh / height, w=bw / width, x=(cx + 0.5) / width, y=(cy + 0.5) / height,
                area_px=area, bbox_px=(rx + bx, ry + by, bw, bh))


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_problem(data: bytes | memoryview) -> str | None:
    """Why a PNG's chunks are damaged (cut short, a chunk's CRC wrong), or None if they are
    whole. Checked before decoding because libpng prints its own complaint about a damaged
    image straight to the process's stderr, beside the one error line the user gets."""
    view = memoryview(data)
    pos = len(PNG_SIGNATURE)
    while pos + 12 <= len(view):
        length = int.from_bytes(view[pos:pos + 4], "big")
        end = pos + 8 + length
        if end + 4 > len(view):
            return f"cut short in a chunk at byte {pos}"
        crc = int.from_bytes(view[end:end + 4], "big")
        if zlib.crc32(view[pos + 4:end]) != crc:
            return f"chunk {bytes(view[pos + 4:pos + 8])!r} at byte {pos} fails its CRC"
        if view[pos + 4:pos + 8] == b"IEND":
            return None
        pos = end + 4
    return "cut short before its IEND chunk"


def decode_bgr(data: Any) -> np.ndarray:
    """CompressedImage bytes (png or jpeg) -> BGR uint8 image (H, W, 3)."""
    buf = np.frombuffer(bytes(data), dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    if buf[:8].tobytes() == PNG_SIGNATURE:
        problem = png_problem(buf.data)
        if problem is not None:
            raise ImageDecodeError(f"png image of {buf.size} bytes does not decode ({problem})")
    # OpenCV's own log is silenced while decoding: its warnings about broken bytes would go
    # straight to stderr, beside the one error line the user gets from us.
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        image = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
    finally:
        cv2.utils.logging.setLogLevel(level)
    if image is None:
        raise ImageDecodeError(f"image of {buf.size} bytes does not decode")
    return image


def default_hues() -> dict[str, int]:
    """name -> hue of the packaged library's blob colours (the blob program's colours_rgb)."""
    colours = parameters_of("sensor", "blob").get("colours_rgb", {})
    return {name: hue_of(tuple(rgb)) for name, rgb in colours.items()}


def detect_blobs(bgr: np.ndarray, names: tuple[str, ...] | None = None,
                 hues: dict[str, int] | None = None) -> dict[str, Blob | None]:
    """Blob of each named colour in a BGR image (None where the colour is not visible); hues:
    name -> hue (`hue_of`), default `default_hues()`; names: which of them (default all)."""
    hues = default_hues() if hues is None else hues
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    return {name: largest_blob(colour_mask(hsv, hues[name])) for name in names or tuple(hues)}


class FrameBlobs:
    """Blobs of the latest camera frame, detected lazily per colour, cached by the image bytes
    (by content, not identity, so a caller that refills one message object online is safe).
    The programs of a step are handed the same decoded message, so the same data object is
    recognised by identity first: a decoded log's numpy array is not copied and compared again
    for each of them (a caller must not overwrite that array in place)."""

    def __init__(self) -> None:
        self._raw: Any = None
        self._data: bytes | None = None
        self._hsv: np.ndarray | None = None
        self._blobs: dict[int, Blob | None] = {}

    def get(self, msg: Any, hue: int) -> Blob | None:
        """The blob of the colour of OpenCV hue `hue` (`hue_of`) in the message's image."""
        raw = msg.data
        if raw is not self._raw:
            self._refresh(raw)
        if hue not in self._blobs:
            self._blobs[hue] = largest_blob(colour_mask(self._hsv, hue))
        return self._blobs[hue]

    def _refresh(self, raw: Any) -> None:
        data = raw if isinstance(raw, bytes) else bytes(raw)
        self._raw = raw
        if data != self._data:  # the same bytes object compares by identity first: free
            self._raw = None  # until the new frame decoded: a failure is raised again
            self._hsv = cv2.cvtColor(decode_bgr(data), cv2.COLOR_BGR2HSV)
            self._data, self._blobs, self._raw = data, {}, raw


# One cache per process: programs of a step share it; a new message replaces it.
FRAME_BLOBS = FrameBlobs()
