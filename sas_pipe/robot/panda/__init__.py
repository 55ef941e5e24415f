"""The Franka Panda arm (pybullet_data's franka_panda/panda.urdf) pushing a puck to a marked
target on the floor: reach, push, retreat. Registered as `panda` (plugin.py)."""
