"""The closed sets of names that scenarios, builders, the CLI and the kernels share, one home each.

Members are ``str`` subclasses, so ``Mode.HYBRID == "hybrid"`` and a plain string from a TOML file
or the command line works wherever a member does. Sets that carry data (character and drum presets,
grips, articulations, dynamics levels, length units) are the keys of their tables in the module that
owns the data, and the schema reads them from there.
"""

from __future__ import annotations

from enum import Enum

__all__ = [
    "CaptureFormat",
    "Choice",
    "Handedness",
    "Location",
    "Mode",
    "ReferenceKind",
    "SampleFormat",
    "SweepMethod",
    "UpAxis",
]


class Choice(str, Enum):
    """A name from a closed set; formats as its value."""

    def __str__(self) -> str:
        return self.value

    @classmethod
    def values(cls) -> tuple[str, ...]:
        """The plain string values, in declaration order."""
        return tuple(member.value for member in cls)


class Mode(Choice):
    """Tracking mode: joint-space springs toward the reference angles (ID), or one DLS IK step per
    simulation step toward the reference tip feeding the same springs (hybrid IK + ID)."""

    JOINT = "joint"
    HYBRID = "hybrid"


class ReferenceKind(Choice):
    """Where a scenario's gesture comes from."""

    STROKE = "stroke"
    FILE = "file"
    MOCAP = "mocap"
    PERFORMER = "performer"


class CaptureFormat(Choice):
    """Motion-capture file formats the importer reads."""

    C3D = "c3d"
    CSV = "csv"
    BVH = "bvh"


class UpAxis(Choice):
    """A capture file's vertical axis."""

    Z = "z"
    Y = "y"


class Handedness(Choice):
    """A capture file's axis convention."""

    RIGHT = "right"
    LEFT = "left"


class Location(Choice):
    """Where the synthetic performer aims its strikes: the head's centre, the usual playing spot,
    the rim, or an explicit point."""

    CENTER = "center"
    NORMAL = "normal"
    RIM = "rim"
    POINT = "point"


class SweepMethod(Choice):
    """How a sweep combines its axes."""

    GRID = "grid"
    ZIP = "zip"
    RANDOM = "random"
    LATIN = "latin"


class SampleFormat(Choice):
    """WAV sample formats."""

    INT16 = "int16"
    FLOAT32 = "float32"
