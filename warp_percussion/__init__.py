"""warp-percussion: batched physics simulation of virtual percussionists in NVIDIA Warp."""

from .character import Character, load_character
from .dataset import load_dataset
from .drum import Drum, load_drum
from .editing import Edit, edit_reference
from .errors import UserError
from .kinematics import forward_dynamics, forward_kinematics
from .mocap.importer import import_mocap
from .performer import perform
from .reference import IntendedStrikes, Reference, load_reference, save_reference
from .report import compare_modes
from .rundir import load_run
from .run import RunResult, run_scenario, run_scenarios

__all__ = [
    "Character",
    "Drum",
    "Edit",
    "IntendedStrikes",
    "Reference",
    "RunResult",
    "UserError",
    "compare_modes",
    "edit_reference",
    "forward_dynamics",
    "forward_kinematics",
    "import_mocap",
    "load_character",
    "load_dataset",
    "load_drum",
    "load_reference",
    "load_run",
    "perform",
    "run_scenario",
    "run_scenarios",
    "save_reference",
]
