"""Blob columns to boxes in pixels, and the detector on the other camera: known answers."""

from __future__ import annotations

import json

import cv2
import numpy as np
import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.errors import InputFileError
from sas_pipe.report.features import (
    FeatureTable,
    blob_bindings,
    blob_boxes,
    detected_boxes,
    read_features,
)
from sas_pipe.robot.spangle import constants as SC


def _table(ranges=None):
    frame = pl.DataFrame({
        "t": [0.0, 0.05], "segment": ["approach", "approach"],
        "s.blob.door.h": [0.5, None], "s.blob.door.w": [0.25, None],
        "s.blob.door.x": [0.5, None], "s.blob.door.y": [0.25, None],
        "s.blob.handle.x": [0.1, 0.2],  # incomplete binding: no h, w, y
        "s.blob_distance.door_handle.dx": [0.0, 0.0],
    }, schema_overrides={c: pl.Float64 for c in ("s.blob.door.h", "s.blob.door.w",
                                                  "s.blob.door.x", "s.blob.door.y")})
    return FeatureTable(frame, ranges or {})


def test_bindings_need_all_four_features():
    assert blob_bindings(_table().frame.columns) == ["door"]


def test_unit_range_boxes_in_pixels():
    b = blob_boxes(_table(), 160, 120)
    np.testing.assert_allclose(b.centers_px["door"][0], [80.0, 30.0])
    np.testing.assert_allclose(b.half_sizes_px["door"][0], [20.0, 30.0])
    assert np.isnan(b.centers_px["door"][1]).all()  # null: not seen


def test_declared_range_is_used():
    ranges = {f"s.blob.door.{p}": (-1.0, 1.0) for p in "xy"}
    ranges.update({f"s.blob.door.{p}": (0.0, 2.0) for p in "hw"})
    b = blob_boxes(_table(ranges), 160, 120)
    np.testing.assert_allclose(b.centers_px["door"][0], [0.75 * 160, 0.625 * 120])
    np.testing.assert_allclose(b.half_sizes_px["door"][0], [0.125 * 160 / 2, 0.25 * 120 / 2])


def test_detector_boxes_are_the_bounding_boxes():
    img = np.full((120, 160, 3), 128, np.uint8)
    r, g, b = SC.BLOB_COLOURS_RGB["handle"]
    cv2.rectangle(img, (30, 40), (49, 49), (round(255 * b), round(255 * g), round(255 * r)), -1)
    png = cv2.imencode(".png", img)[1].tobytes()
    boxes = detected_boxes(np.array([0.1]), [png], ["handle", "door"])
    np.testing.assert_allclose(boxes.centers_px["handle"][0], [40.0, 45.0])
    np.testing.assert_allclose(boxes.half_sizes_px["handle"][0], [10.0, 5.0])
    assert np.isnan(boxes.centers_px["door"][0]).all()


def test_undecodable_frame_is_named():
    with pytest.raises(InputFileError, match="frame 0 at t = 0.100 s"):
        detected_boxes(np.array([0.1]), [b"\x89PNG\r\n\x1a\nbroken"], ["door"])


def test_read_features_ranges_and_camera(tmp_path):
    path = tmp_path / "d.parquet"
    pl.DataFrame({"t": [0.0], "segment": ["approach"]}).write_parquet(path, metadata={
        C.RANGES_METADATA_KEY: json.dumps({"s.x": [0, 2]}),
        "sas_pipe.featurize": json.dumps({"topics": {"camera": SC.TOPIC_CAMERA_RIGHT_IMAGE}})})
    t = read_features(path)
    assert t.ranges == {"s.x": (0.0, 2.0)}
    assert t.camera_topic == SC.TOPIC_CAMERA_RIGHT_IMAGE


def test_not_a_feature_table(tmp_path):
    path = tmp_path / "d.parquet"
    pl.DataFrame({"a": [1]}).write_parquet(path)
    with pytest.raises(InputFileError, match="no column 't'"):
        read_features(path)
    path.write_bytes(b"nope")
    with pytest.raises(InputFileError, match="cannot read"):
        read_features(path)
