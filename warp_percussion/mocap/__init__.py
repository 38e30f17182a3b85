"""Motion-capture import: C3D, CSV and BVH readers and writers, track cleaning and strike detection.

Readers give clean, time-uniform tracks in metres, z up, right-handed; aligning them to the drum
and the character is a later step.
"""

from .bvh import read_bvh, write_bvh
from .c3d import read_c3d, write_c3d
from .captures import (
    JointAngleCapture,
    MarkerCapture,
    RigidBodyCapture,
    euler_to_matrix,
    matrix_to_euler,
)
from .cleaning import (
    MocapWarning,
    axes_matrix,
    check_units,
    fill_gaps,
    lowpass,
    smooth_preserving_impacts,
)
from .csv import read_csv, write_csv
from .strikes import Strikes, find_strikes

__all__ = [
    "JointAngleCapture",
    "MarkerCapture",
    "MocapWarning",
    "RigidBodyCapture",
    "Strikes",
    "axes_matrix",
    "check_units",
    "euler_to_matrix",
    "fill_gaps",
    "find_strikes",
    "lowpass",
    "matrix_to_euler",
    "read_bvh",
    "read_c3d",
    "read_csv",
    "smooth_preserving_impacts",
    "write_bvh",
    "write_c3d",
    "write_csv",
]
