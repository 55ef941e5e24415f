"""Spangle opening a door in PyBullet: the world, the robot and its sensors, the demonstrator,
one episode (build, step, save and restore), the messages it logs, the actuation of a policy's
command levels, the segments' goal tests and its episode parameters (config.py)."""
