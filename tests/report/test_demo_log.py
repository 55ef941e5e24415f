"""Reading a demonstration's MCAP log: counts, times, geometry, poses, bad files."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.errors import InputFileError
from sas_pipe.report.demo_log import read_demo_log_file
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.report_log import DemoSpec, K, base_x, write_log


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return read_demo_log_file(write_log(tmp_path_factory.mktemp("log") / "d7.mcap",
                                        DemoSpec("d7", 24)))


def test_cameras(demo):
    assert set(demo.cameras) == {"left", "right"}
    cam = demo.cameras["left"]
    assert len(cam.images) == 12 and cam.media_type == "image/png"
    np.testing.assert_allclose(cam.t_s, np.arange(0, 24, 2) * 0.05)
    assert (cam.width_px, cam.height_px) == (SC.CAMERA_WIDTH_PX, SC.CAMERA_HEIGHT_PX)
    np.testing.assert_allclose(cam.k, np.reshape(K, (3, 3)))
    assert cam.images[0][:8] == b"\x89PNG\r\n\x1a\n"


def test_sonar_and_poses(demo):
    s = demo.sonar
    assert s.ranges_m.shape == (24, SC.SONAR_COUNT)
    assert s.angle_min_rad == 0.0
    assert s.angle_increment_rad == pytest.approx(2 * np.pi / 24, rel=1e-6)  # float32 on wire
    assert np.isinf(s.ranges_m[0, 12])
    base = demo.poses[SC.FRAME_BASE]
    np.testing.assert_allclose(base.translation_m[:, 0], [base_x(i) for i in range(24)])
    np.testing.assert_allclose(base.quaternion_xyzw[0], [0, 0, 0, 1])
    assert set(demo.poses) >= {SC.FRAME_DOOR, SC.FRAME_HANDLE, SC.FRAME_WRIST,
                               SC.FRAME_CAMERA_LEFT, SC.FRAME_CAMERA_RIGHT}


def test_segments_and_metadata(demo):
    changes = demo.segments.changes()
    assert changes.names == list(SC.SEGMENTS)
    np.testing.assert_allclose(changes.t_s, np.arange(6) * 4 * 0.05)
    assert len(demo.segments.names) == 24
    assert demo.metadata["success"] == "true"


def test_log_without_segments_is_rejected(tmp_path):
    from sas_pipe.robot.spangle.testing import messages as rosmsgs

    path = tmp_path / "empty.mcap"
    with path.open("wb") as f:
        rosmsgs.make_writer(f).finish()
    with pytest.raises(InputFileError, match="no messages on /spangle/segment"):
        read_demo_log_file(path, "empty")


def test_not_an_mcap_file(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"not an mcap file at all")
    with pytest.raises(InputFileError, match="not a readable log"):
        read_demo_log_file(p)
