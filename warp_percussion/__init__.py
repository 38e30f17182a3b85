"""warp-percussion: batched physics simulation of virtual percussionists in NVIDIA Warp."""

from .character import Character, load_character
from .dataset import load_dataset
from .errors import UserError
from .kinematics import forward_dynamics, forward_kinematics
from .mocap.importer import import_mocap
from .reference import IntendedStrikes, Reference, load_reference, save_reference
from .run import RunResult, run_scenario

__all__ = [
    "Character",
    "IntendedStrikes",
    "Reference",
    "RunResult",
    "UserError",
    "forward_dynamics",
    "forward_kinematics",
    "import_mocap",
    "load_character",
    "load_dataset",
    "load_reference",
    "run_scenario",
    "save_reference",
]
