"""Blob programs: known rectangles in synthetic images give exactly their h, w, x, y."""

import cv2
import numpy as np
import pytest

from sas_pipe.programs.blob_detect import detect_blobs
from sas_pipe.programs.program import ProgramInputError, as_message
from sas_pipe.programs.registry import SENSORS
from sas_pipe.robot.spangle.testing.featurize_log import H, W, bgr


def canvas():
    return np.full((H, W, 3), 128, np.uint8)


def rect(img, name, x, y, w, h, scale=1.0):
    colour = tuple(int(scale * c) for c in bgr(name))
    cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), colour, -1)


def msg(img):
    return as_message({"format": "png", "data": cv2.imencode(".png", img)[1].tobytes()})


def expected(x, y, w, h):
    # Pixel i covers [i, i+1): a rectangle's centroid is x0 + w / 2.
    return {"h": h / H, "w": w / W, "x": (x + w / 2) / W, "y": (y + h / 2) / H}


@pytest.mark.parametrize("name", ["door", "handle", "wrist"])
@pytest.mark.parametrize("x,y,w,h", [(10, 20, 30, 40), (0, 0, 160, 120), (150, 110, 2, 2),
                                     (77, 3, 5, 60)])
def test_rectangle_gives_exactly_its_size_and_centroid(name, x, y, w, h):
    img = canvas()
    rect(img, name, x, y, w, h)
    prog = SENSORS["blob"](name)
    prog.update("camera", msg(img))
    got = prog.features()
    want = {f"s.blob.{name}.{k}": v for k, v in expected(x, y, w, h).items()}
    assert got == pytest.approx(want, abs=1e-12)


def test_shading_specks_and_other_colours_do_not_change_the_blob():
    img = canvas()
    rect(img, "door", 30, 10, 50, 30)
    rect(img, "door", 30, 40, 50, 30, scale=0.45)  # the shaded lower half
    rect(img, "handle", 90, 60, 8, 4)  # another colour next to it
    img[100, 5] = bgr("door")  # a one-pixel speck
    img[110, 0:40] = bgr("door")  # a one-pixel line, smaller than the door
    rect(img, "door", 140, 100, 4, 4)  # a smaller second door-coloured blob
    img[5, 150] = img[7, 152] = bgr("wrist")  # specks of the wrist's colour: not a blob
    blobs = detect_blobs(img)
    assert blobs["door"].as_dict() == pytest.approx(expected(30, 10, 50, 60), abs=1e-12)
    assert blobs["handle"].as_dict() == pytest.approx(expected(90, 60, 8, 4), abs=1e-12)
    assert blobs["wrist"] is None


def test_a_thin_far_handle_is_still_a_blob():
    img = canvas()
    img[71, 99:103] = bgr("handle")  # what Spangle sees of the handle from 2.4 m: 1 x 4 px
    assert detect_blobs(img)["handle"].as_dict() == pytest.approx(expected(99, 71, 4, 1))


def test_a_thin_occluder_does_not_split_the_blob():
    img = canvas()
    rect(img, "door", 20, 20, 60, 60)
    img[20:80, 50:52] = (60, 60, 60)  # a 2-px arm link in front of the door
    got = detect_blobs(img)["door"]
    assert got.bbox_px == (20, 20, 60, 60)
    assert got.as_dict() == pytest.approx(expected(20, 20, 60, 60), abs=1e-12)


def test_grey_and_unsaturated_colours_are_not_blobs():
    img = canvas()
    img[:, :80] = (200, 180, 170)  # a pale, slightly blue wall: door hue but unsaturated
    img[:, 80:] = (5, 10, 30)  # near black
    assert detect_blobs(img) == {"door": None, "handle": None, "wrist": None}


def test_blob_is_null_when_not_visible_then_follows_the_latest_frame():
    prog = SENSORS["blob"]("handle")
    prog.update("camera", msg(canvas()))
    assert set(prog.features().values()) == {None}
    img = canvas()
    rect(img, "handle", 40, 40, 10, 6)
    prog.update("camera", msg(img))
    assert prog.features()["s.blob.handle.w"] == pytest.approx(10 / W)


def test_blob_distance_is_a_and_b_minus_a():
    img = canvas()
    rect(img, "door", 10, 10, 60, 100)
    rect(img, "handle", 50, 60, 6, 4)
    prog = SENSORS["blob_distance"]("door_handle")
    prog.update("camera", msg(img))
    # The handle in front of the door cuts a hole in the door's blob: its centroid is that of
    # the rectangle minus the hole (computed here from the pixel coordinates directly).
    door = np.zeros((H, W), bool)
    door[10:110, 10:70] = True
    door[60:64, 50:56] = False
    ys, xs = np.nonzero(door)
    a = {"h": 100 / H, "w": 60 / W, "x": (xs.mean() + 0.5) / W, "y": (ys.mean() + 0.5) / H}
    b = expected(50, 60, 6, 4)
    want = {**a, **{f"d{k}": b[k] - a[k] for k in "hwxy"}}
    assert prog.features() == pytest.approx(
        {f"s.blob_distance.door_handle.{k}": v for k, v in want.items()}, abs=1e-12)


def test_blob_distance_deltas_null_without_b_and_all_null_without_a():
    img = canvas()
    rect(img, "handle", 50, 60, 6, 4)
    prog = SENSORS["blob_distance"]("handle_wrist")
    prog.update("camera", msg(img))
    got = prog.features()
    assert got["s.blob_distance.handle_wrist.x"] == pytest.approx(53 / W)
    assert got["s.blob_distance.handle_wrist.dx"] is None
    prog = SENSORS["blob_distance"]("door_handle")
    prog.update("camera", msg(img))
    assert set(prog.features().values()) == {None}


def test_undecodable_image_is_an_input_error():
    prog = SENSORS["blob"]("door")
    with pytest.raises(ProgramInputError, match="does not decode"):
        prog.update("camera", as_message({"format": "png", "data": b"not an image"}))


def test_a_refilled_message_object_is_decoded_again():
    # Online, a caller may reuse one message object and refill its data every frame.
    img = canvas()
    rect(img, "door", 10, 10, 20, 20)
    m = msg(img)
    prog = SENSORS["blob"]("door")
    prog.update("camera", m)
    first = prog.features()["s.blob.door.x"]
    img2 = canvas()
    rect(img2, "door", 100, 10, 20, 20)
    m.data = cv2.imencode(".png", img2)[1].tobytes()
    prog.update("camera", m)
    assert first == pytest.approx(20 / W)
    assert prog.features()["s.blob.door.x"] == pytest.approx(110 / W)
