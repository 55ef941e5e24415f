"""The robots and their tasks in the simulator, behind one small interface (interface.py):
the registry that record's `--robot` chooses from and the closed loop picks by a log's robot
(registry.py), recording one demonstration to one log (recording.py), and a package per robot
(Spangle opening a door: spangle/; the Franka Panda pushing a puck: panda/), which only the
registry imports. record, evaluate and refine run them, featurize, report and export read
their facts through the interface; no stage reaches into another for it."""
