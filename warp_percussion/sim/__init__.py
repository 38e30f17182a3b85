"""Layer 3: the batched simulation: the data declarations (``types``), putting bodies on the device
(``io``), the simulator, kinematics queries, the strike table and stick-collision checks."""
