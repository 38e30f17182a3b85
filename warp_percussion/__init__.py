"""warp-percussion: batched physics simulation of virtual percussionists in NVIDIA Warp."""

import os as _os

# ``kernels/`` and ``scenarios/`` sit at the repository's top level (the project's mandated shape).
# An installed copy has them inside the package; a source checkout finds them beside it, so the
# tree imports as it stands (``python -c "import warp_percussion.kernels"`` from the root, Ray
# workers started there).
_ROOT = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
if not _os.path.isdir(_os.path.join(__path__[0], "kernels")) and _os.path.isfile(
        _os.path.join(_ROOT, "kernels", "__init__.py")):
    __path__.append(_ROOT)

from .bodies.character import Character, load_character
from .bodies.drum import Drum, load_drum
from .bodies.reference import IntendedStrikes, Reference, load_reference, save_reference
from .core.errors import UserError
from .gestures.editing import Edit, edit_reference
from .gestures.performer import perform
from .mocap.importer import import_mocap
from .outputs.dataset import load_dataset
from .outputs.mjcf import character_to_mjcf
from .outputs.report import compare_modes
from .outputs.rundir import load_run
from .pipeline.run import RunResult, run_scenario, run_scenarios
from .sim.kinematics import forward_dynamics, forward_kinematics

__all__ = [
    "Character",
    "Drum",
    "Edit",
    "IntendedStrikes",
    "Reference",
    "RunResult",
    "UserError",
    "character_to_mjcf",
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
