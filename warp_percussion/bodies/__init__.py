"""Layer 2 (above :mod:`warp_percussion.kernels`): the things that are simulated, each described on
the host: characters (arm, grip, stick), drums, the head's membrane modes and gesture references."""
