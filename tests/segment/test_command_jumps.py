"""command_jumps: a level's jump (a change of the command's law in one step) is found at its
step; a smooth curve, a kink and a clip entered continuously are not jumps."""

from __future__ import annotations

import numpy as np
import pytest

from sas_pipe.segment import command_jumps
from sas_pipe.segment.jumps import jump_z

SD = 0.01


def synthetic(seed: int = 0) -> np.ndarray:
    """300 steps, four levels: a ramp that jumps by 10 noise sd at step 100 (a new set-point),
    a slow hump (one smooth law, like a line follower's turn), a kink at step 200 (a slope
    change, the level continuous), a ramp clipped at 0.3 from step 150 (a clip entered
    continuously); white noise of sd SD on each."""
    t = np.arange(300, dtype=float)
    a = 0.001 * t + np.where(t >= 100, 0.1, 0.0)
    hump = 0.5 * np.sin(np.pi * t / 300)
    kink = np.where(t < 200, 0.001 * t, 0.2 - 0.002 * (t - 200))
    clip = np.minimum(0.002 * t, 0.3)
    rng = np.random.default_rng(seed)
    return np.column_stack([a, hump, kink, clip]) + rng.normal(0.0, SD, (300, 4))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jump_found_and_nothing_else(seed):
    assert command_jumps(synthetic(seed), SD) == [100]


def test_two_jumps_of_two_levels_and_sign():
    y = synthetic(3)
    y[220:, 1] -= 0.2                      # the hump's law changes at 220
    assert command_jumps(y, SD) == [100, 220]
    z = jump_z(y, SD)
    assert z[100, 0] > 5 and z[220, 1] < -5


def test_jumps_nine_steps_apart():
    y = synthetic(5)
    y[109:, 0] -= 0.1                      # the ramp's law changes back 9 steps later
    assert command_jumps(y, SD) == [100, 109]


def test_floor_per_column_and_threshold():
    y = synthetic(4)
    # a floor of 5 x the noise on the jumping level hides its 10-sd jump at z = 5 ...
    assert command_jumps(y, np.array([5 * SD, SD, SD, SD])) == []
    # ... which a lower threshold finds again (that level alone: its noise is under the floor)
    assert command_jumps(y[:, :1], 5 * SD, z=1.5) == [100]


def test_bad_inputs():
    with pytest.raises(ValueError, match="steps, levels"):
        command_jumps(np.zeros(50), SD)
    with pytest.raises(ValueError, match="positive"):
        command_jumps(np.zeros((50, 2)), 0.0)
    with pytest.raises(ValueError, match="positive"):
        command_jumps(np.zeros((50, 2)), SD, z=0)
