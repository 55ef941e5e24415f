"""A LeRobot dataset written by LeRobot's own writer (LeRobotDataset.create, add_frame,
save_episode), not by sas-pipe: a base that drives toward a blue panel, its camera drawn, its
joints named as a user's robot names them. featurize then reads it with a column map:

    . /tmp/lrvenv/bin/activate   # the environment of check_independent.py
    python studies/lerobot_roundtrip/foreign_dataset.py OUT
    # sas-pipe's environment:
    sas-pipe featurize RUN --logs OUT --clock joint_states --abstractions LIB.toml \\
        --lerobot-column 'cmd_vel.linear.x=action[base.speed]' \\
        --lerobot-column 'cmd_vel.angular.z=action[base.turn]' \\
        --lerobot-column camera=observation.images.front

It imports nothing of sas_pipe; the blue is the door's colour (sas_pipe.constants).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np

DOOR_RGB = (26, 89, 230)   # BLOB_COLOURS_RGB["door"] * 255
N_EPISODES, N_FRAMES, FPS = 3, 40, 20


def frame_image(k: int, e: int) -> np.ndarray:
    """The panel grows as the base drives toward it (its width in pixels = 20 + 2 k)."""
    img = np.full((120, 160, 3), 90, np.uint8)
    w = 20 + 2 * k
    x0 = 80 - w // 2 + 5 * e
    img[30:90, max(x0, 0):min(x0 + w, 160)] = DOOR_RGB
    return img


def main(out: Path) -> None:
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    names = ["left_wheel", "right_wheel", "pan"]
    ds = LeRobotDataset.create(
        repo_id="local/foreign", fps=FPS, root=out, robot_type="toy_base", use_videos=False,
        features={
            "observation.state": {"dtype": "float32", "shape": (3,), "names": names},
            "observation.images.front": {"dtype": "image", "shape": (120, 160, 3),
                                         "names": ["height", "width", "channels"]},
            "action": {"dtype": "float32", "shape": (2,), "names": ["base.speed", "base.turn"]},
        })
    for e in range(N_EPISODES):
        for k in range(N_FRAMES):
            ds.add_frame({
                "observation.state": np.array([0.1 * k, 0.1 * k, 0.01 * e], np.float32),
                "observation.images.front": frame_image(k, e),
                "action": np.array([0.3 - 0.005 * k, 0.02 * (e - 1)], np.float32),
                "task": "drive to the blue panel"})
        ds.save_episode()
    ds.finalize()
    print(f"wrote {N_EPISODES} episodes of {N_FRAMES} frames to {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
