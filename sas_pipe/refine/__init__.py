"""refine: improve each segment's fitted policy by episodic policy search in the simulator."""
