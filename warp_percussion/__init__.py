"""warp-percussion: batched physics simulation of virtual percussionists in NVIDIA Warp."""

from .character import Character, load_character
from .errors import UserError
from .kinematics import forward_dynamics, forward_kinematics
from .reference import IntendedStrikes, Reference

__all__ = [
    "Character",
    "IntendedStrikes",
    "Reference",
    "UserError",
    "forward_dynamics",
    "forward_kinematics",
    "load_character",
]
