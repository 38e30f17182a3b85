"""Layer 4: making gestures: the prioritised IK, the built-in stroke, the synthetic performer and
Cartesian gesture edits."""
