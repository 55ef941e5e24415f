"""Closed loop in the simulator: a fitted policy run from a demonstration's saved segment start
(rollout), the programs fed online from the robot's own sensors (online), the start states and
demonstrated tracks read from a log (startstate, demotrack) and the held-out start logs
(heldout). evaluate and refine both run it."""
