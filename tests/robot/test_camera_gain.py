"""The camera's exposure gain through a 256-level table (sensors.gained) against the float64
expression it replaced: the same bytes for every level, and on whole frames."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.robot.spangle.sensors import gained


def _reference(rgb: np.ndarray, gain: float) -> np.ndarray:
    lit = rgb * gain
    return np.clip(lit, 0, 255, out=lit).astype(np.uint8)


@pytest.mark.parametrize("gain", [1.0, 0.98, 1.02, 255 / 254, 1.5, 0.5, 0.0, -0.1, 3.0])
def test_gain_is_the_float_expression_bit_for_bit(gain):
    levels = np.arange(256, dtype=np.uint8).reshape(16, 16)
    rgba = np.random.default_rng(1).integers(0, 256, (120, 160, 4), dtype=np.uint8)
    frame = rgba[:, :, :3]   # a view of the renderer's RGBA buffer, as render() passes it
    for rgb in (np.stack([levels] * 3, axis=-1), frame):
        out, ref = gained(rgb, gain), _reference(rgb, gain)
        assert out.dtype == np.uint8 and out.shape == rgb.shape
        assert out.tobytes() == ref.tobytes()


def test_gain_on_random_draws():
    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    for gain in 1.0 + rng.normal(0.0, 0.02, 50):
        assert gained(rgb, float(gain)).tobytes() == _reference(rgb, float(gain)).tobytes()
