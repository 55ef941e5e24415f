"""Read a feature table and turn its blob columns into boxes in image pixels."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe import constants as C
from sas_pipe.artifacts.feature_table import read_topics
from sas_pipe.errors import InputFileError
from sas_pipe.programs.blob_detect import decode_bgr, detect_blobs

_BLOB_COLUMN = re.compile(r"^s\.blob\.([^.]+)\.(h|w|x|y)$")


@dataclass(frozen=True)
class FeatureTable:
    """One demonstration's feature table and its declared column ranges {column: (lo, hi)}."""

    frame: pl.DataFrame
    ranges: dict[str, tuple[float, float]]
    camera_topic: str | None = None  # the topic the blob program read, from featurize's metadata


def read_features(path: str | Path) -> FeatureTable:
    """Read RUN/features/<demo_id>.parquet; errors name the file and what is wrong with it."""
    path = Path(path)
    try:
        frame = pl.read_parquet(path)
        meta = pl.read_parquet_metadata(path)
    except Exception as exc:  # noqa: BLE001 - polars raises several types for a damaged file
        raise InputFileError(path, f"cannot read this feature table ({exc}); "
                                   "run `sas-pipe featurize` again") from None
    missing = [c for c in ("t", "segment") if c not in frame.columns]
    if missing:
        raise InputFileError(path, f"not a feature table: no column {missing[0]!r}")
    ranges: dict[str, tuple[float, float]] = {}
    raw = meta.get(C.RANGES_METADATA_KEY)
    if raw:
        try:
            ranges = {k: (float(v[0]), float(v[1])) for k, v in json.loads(raw).items()}
        except (ValueError, TypeError, IndexError):
            raise InputFileError(path, f"metadata {C.RANGES_METADATA_KEY} is not a JSON "
                                       "object of [lo, hi] pairs") from None
    # featurize records its topics (docs/featurize: provenance metadata); optional
    camera_topic = (read_topics(path) or {}).get("camera")
    return FeatureTable(frame.sort("t"), ranges, camera_topic)


@dataclass(frozen=True)
class BlobBoxes:
    """The blob program's detections as image boxes, one row per feature-table step.

    t_s: (n,) s. For each binding: centers_px (n, 2) and half_sizes_px (n, 2), NaN where the
    blob was not seen (a null in the table).
    """

    t_s: np.ndarray
    centers_px: dict[str, np.ndarray]
    half_sizes_px: dict[str, np.ndarray]


def blob_bindings(columns: list[str]) -> list[str]:
    """Bindings with all four of h, w, x, y in the table, in order of first appearance."""
    seen: dict[str, set[str]] = {}
    for c in columns:
        m = _BLOB_COLUMN.match(c)
        if m:
            seen.setdefault(m.group(1), set()).add(m.group(2))
    return [b for b, parts in seen.items() if parts == {"h", "w", "x", "y"}]


def blob_boxes(table: FeatureTable, width_px: int, height_px: int) -> BlobBoxes:
    """Boxes in pixels for every blob binding, for an image of width_px x height_px.

    The blob program normalises to the image over its declared range (DESIGN.md: [lo, hi] in the
    table's metadata; [0, 1] when none is declared): x maps lo..hi to 0..width, and a width w
    to w / (hi - lo) of the image's width; likewise y and h with the height.
    """
    frame = table.frame
    t = frame["t"].to_numpy().astype(np.float64)
    centers: dict[str, np.ndarray] = {}
    halves: dict[str, np.ndarray] = {}
    for b in blob_bindings(frame.columns):
        cols = {p: f"{C.SENSOR_PREFIX}blob.{b}.{p}" for p in "hwxy"}
        val = {p: frame[c].cast(pl.Float64).fill_null(np.nan).to_numpy() for p, c in cols.items()}
        span = {p: table.ranges.get(c, (0.0, 1.0)) for p, c in cols.items()}
        # position: lo..hi -> 0..1 of the image; size: a length in units of (hi - lo)
        frac = {p: (val[p] - span[p][0]) / (span[p][1] - span[p][0]) for p in "xy"}
        size = {p: val[p] / (span[p][1] - span[p][0]) for p in "hw"}
        centers[b] = np.column_stack([frac["x"] * width_px, frac["y"] * height_px])
        halves[b] = np.column_stack([size["w"] * width_px / 2, size["h"] * height_px / 2])
    return BlobBoxes(t, centers, halves)


def detected_boxes(t_s: np.ndarray, images: list[bytes], bindings: list[str],
                   source: str = "camera", hues: dict[str, int] | None = None) -> BlobBoxes:
    """Run the blob program's own detector on a camera's frames: boxes (pixels) per frame.

    For the camera the feature table did not use: the same OpenCV colour segmentation, so both
    images show what the blob program sees. Boxes are the blob's bounding box; NaN when unseen.
    hues: binding -> hue of the library the table was made with (default the packaged one's).
    """
    n = len(images)
    centers = {b: np.full((n, 2), np.nan) for b in bindings}
    halves = {b: np.full((n, 2), np.nan) for b in bindings}
    for i, data in enumerate(images):
        try:
            bgr = decode_bgr(data)
        except ValueError as exc:
            raise InputFileError(source, f"frame {i} at t = {t_s[i]:.3f} s: {exc}") from None
        for b, blob in detect_blobs(bgr, tuple(bindings), hues).items():
            if blob is not None:
                x, y, w, h = blob.bbox_px
                centers[b][i] = (x + w / 2, y + h / 2)
                halves[b][i] = (w / 2, h / 2)
    return BlobBoxes(np.asarray(t_s, dtype=np.float64), centers, halves)
