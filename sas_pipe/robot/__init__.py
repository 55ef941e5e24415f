"""The robot and its task in the simulator: Spangle opening a door in PyBullet. The world,
the robot and its sensors, the demonstrator, one episode (build, step, save and restore),
the messages it logs, the actuation of a policy's command levels and the segments' goal tests;
its episode parameters (config.py). record, evaluate and refine run it; no stage reaches into
another for it."""
