"""VoliroX shared core: what the simulator and the ground station both need, once."""
