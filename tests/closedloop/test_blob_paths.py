"""The blob programs' largest component from one labelling with statistics
(`cv2.connectedComponentsWithStats`: bounding box, area and centroid of every component)
against the labels, areas, mask and moments it replaces: the same blob, field for field,
types included, on random masks of rectangles, specks and holes, ties of equal area too."""

from __future__ import annotations

import cv2
import numpy as np

from sas_pipe.programs.blob_detect import MIN_AREA_PX, Blob, close_mask, largest_blob


def _largest_blob_as_before(mask: np.ndarray) -> Blob | None:
    if not cv2.hasNonZero(mask):
        return None
    mask = close_mask(mask)
    rx, ry, rw, rh = cv2.boundingRect(mask)
    if rw == 0:
        return None
    roi = mask[ry:ry + rh, rx:rx + rw]
    n, labels = cv2.connectedComponents(roi, connectivity=8)
    if n > 2:
        areas = np.bincount(labels.ravel(), minlength=n)
        areas[0] = 0
        roi = np.where(labels == int(np.argmax(areas)), np.uint8(255), np.uint8(0))
        bx, by, bw, bh = cv2.boundingRect(roi)
    else:
        bx, by, bw, bh = 0, 0, rw, rh
    m = cv2.moments(roi, binaryImage=True)
    if m["m00"] < MIN_AREA_PX:
        return None
    cx, cy = rx + m["m10"] / m["m00"], ry + m["m01"] / m["m00"]
    height, width = mask.shape
    return Blob(h=bh / height, w=bw / width, x=(cx + 0.5) / width, y=(cy + 0.5) / height,
                area_px=round(m["m00"]), bbox_px=(rx + bx, ry + by, bw, bh))


def _masks(rng: np.random.Generator, count: int):
    h, w = 30, 40
    for _ in range(count):
        mask = np.zeros((h, w), np.uint8)
        for _ in range(rng.integers(0, 5)):
            x, y = rng.integers(0, w), rng.integers(0, h)
            mask[y:y + rng.integers(1, 12), x:x + rng.integers(1, 15)] = 255
        if rng.random() < 0.4:
            mask[rng.random((h, w)) < rng.random() * 0.08] = 255   # specks
        if rng.random() < 0.3:
            mask[rng.random((h, w)) < 0.5] = 0                     # holes
        yield mask
    tie = np.zeros((h, w), np.uint8)   # two components of equal area: the first labelled
    tie[2:6, 3:7] = tie[20:24, 30:34] = 255
    yield tie
    yield np.zeros((h, w), np.uint8)
    speck = np.zeros((h, w), np.uint8)
    speck[5, 5] = 255
    yield speck


def test_largest_blob_from_stats_is_the_moments_path():
    rng = np.random.default_rng(0)
    found = 0
    for mask in _masks(rng, 1500):
        new, old = largest_blob(mask.copy()), _largest_blob_as_before(mask.copy())
        assert new == old, (new, old)
        if new is not None:
            found += 1
            assert all(type(getattr(new, f)) is float for f in ("h", "w", "x", "y"))
            assert type(new.area_px) is int and all(type(v) is int for v in new.bbox_px)
    assert found > 1000
