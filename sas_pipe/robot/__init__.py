"""The robots and their tasks in the simulator, behind one small interface (interface.py):
the registry that record's `--robot` chooses from and the closed loop picks by a log's robot
(registry.py), recording one demonstration to one log (recording.py), and a package per robot
(Spangle opening a door in PyBullet: spangle/). record, evaluate and refine run them; no stage
reaches into another for it."""
