"""warp-percussion: batched physics simulation of virtual percussionists in NVIDIA Warp.

In a notebook::

    import warp_percussion as wp_perc

    result = wp_perc.run_scenario("french-legato", overrides={"variants": 4}, progress=True)
    result                                  # <RunResult 'french-legato': 4 variant(s), mode hybrid, ...>
    result.metrics                          # DataFrame, one row per variant
    result.strikes                          # DataFrame, one row per strike
    result.save("runs/legato")
    wp_perc.export_usd(result, "legato.usdc")          # for Blender, usdview, Houdini, Omniverse
    wp_perc.render(result, "legato.mp4")               # pyvista, off screen
    wp_perc.write_audio(result, "runs/legato/audio")   # one WAV per variant
    wp_perc.load_run("runs/legato")                    # the same result, read back
    wp_perc.run_sweep(wp_perc.load_sweep("gains"), "data/gains", progress=True)
    wp_perc.load_dataset("data/gains")                 # one row per strike
    wp_perc.load_variants("data/gains")                # one row per variant: parameters and metrics

Long calls take ``progress=True`` for a bar, or a callback (see :mod:`warp_percussion.core.progress`).
Warp is as quiet as in the CLI (no banner, no line per kernel module); ``warp.config.log_level =
warp.LOG_INFO`` after this import brings its lines back.
"""

import os as _os

__version__ = "0.4.0"
"""The package version (pyproject.toml reads it from here)."""

# ``kernels/`` and ``scenarios/`` sit at the repository's top level (the project's mandated shape).
# An installed copy has them inside the package; a source checkout finds them beside it, so the
# tree imports as it stands (``python -c "import warp_percussion.kernels"`` from the root, Ray
# workers started there).
_ROOT = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
if not _os.path.isdir(_os.path.join(__path__[0], "kernels")) and _os.path.isfile(
        _os.path.join(_ROOT, "kernels", "__init__.py")):
    __path__.append(_ROOT)

import warp as _wp

if _wp.config.log_level == _wp.LOG_INFO:  # Warp's default, not the user's choice
    _wp.config.log_level = _wp.LOG_WARNING  # as quiet as the CLI: no banner, no line per kernel module loaded

from .bodies.character import Character, load_character
from .bodies.drum import Drum, load_drum
from .bodies.kit import Kit, load_kit
from .bodies.reference import IntendedStrikes, Reference, load_reference, save_reference
from .core.errors import UserError
from .gestures.editing import Edit, edit_reference
from .gestures.performer import perform
from .mocap.importer import import_mocap
from .outputs.audiofiles import write_run_audio as write_audio
from .outputs.dataset import load_dataset, load_variants, run_sweep
from .outputs.mjcf import character_to_mjcf
from .outputs.render import render
from .outputs.report import compare_modes
from .outputs.rundir import load_run
from .outputs.usd import export_usd
from .pipeline.play import PlayResult
from .pipeline.play import play_files as play
from .pipeline.run import RunResult, run_scenario, run_scenarios
from .pipeline.sweep import load_sweep
from .sim.kinematics import forward_dynamics, forward_kinematics

__all__ = [
    "Character",
    "Drum",
    "Edit",
    "IntendedStrikes",
    "Kit",
    "PlayResult",
    "Reference",
    "RunResult",
    "UserError",
    "character_to_mjcf",
    "compare_modes",
    "edit_reference",
    "export_usd",
    "forward_dynamics",
    "forward_kinematics",
    "import_mocap",
    "load_character",
    "load_dataset",
    "load_drum",
    "load_kit",
    "load_reference",
    "load_run",
    "load_sweep",
    "load_variants",
    "perform",
    "play",
    "render",
    "run_scenario",
    "run_scenarios",
    "run_sweep",
    "save_reference",
    "write_audio",
]
