"""Drums: a circular head in a plane with a rim (hoop) at its edge, placed in the world.

The head is a disk of radius ``radius`` centred at ``center`` with unit ``normal`` (pointing away
from the shell, toward the player's stick). The rim is a torus of tube radius ``rim_radius`` whose
centre circle has radius ``radius + rim_radius`` and sits ``rim_height`` above the head plane. Both
are contact surfaces with a Hunt–Crossley law ``f = k δ^1.5 (1 + c δ̇)`` (docs/physics.md §5); the stick's
tip (or a mallet's felt head) is the other body of the contact, and its own compliance enters as a
Hertzian spring in series (:func:`effective_stiffness`).

Presets are sized after real instruments; the default head stiffness is chosen so that a
drumstick's contact lasts 3–8 ms over the range of striking speeds (pp … ff).
"""

from __future__ import annotations

import difflib
import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.errors import UserError
from ..core.units import INCH
from ..kernels.contact import BELOW_HEAD

__all__ = ["DEFAULT_CENTER", "Drum", "PRESET_NAMES", "effective_stiffness", "load_drum", "out_of_reach"]


@dataclass(frozen=True)
class Drum:
    """One drum, in the world frame.

    Attributes:
        name: Preset name.
        center: Head centre [m], shape (3,).
        normal: Unit head normal, shape (3,) (``+z`` for a flat drum).
        radius: Head radius [m].
        rim_radius: Tube radius of the hoop [m].
        rim_height: Height of the hoop's centre circle above the head plane [m].
        shell_depth: Depth of the shell below the head [m] (geometry for export only).
        head_stiffness: Hunt–Crossley stiffness ``k`` of the head [N/m^1.5].
        head_damping: Hunt–Crossley damping ``c`` of the head [s/m].
        rim_stiffness: Hunt–Crossley stiffness of the rim [N/m^1.5].
        rim_damping: Hunt–Crossley damping of the rim [s/m].
        friction: Coulomb friction coefficient [-] (head and rim).
        friction_velocity: Slip speed [m/s] below which friction is regularised (linear).
        membrane: Membrane sound preset of :mod:`warp_percussion.bodies.membrane` (snare, tom, timpano).
        two_sided: A plate struck from either side (a cymbal): below its plane the underside is a
            surface like the top; a drum's head pushes only up (from ``BELOW_HEAD`` under it).
        plate_mass: Mass [kg] of a plate that tilts on its stand about its centre (a thin disc:
            inertia ``m R² / 4`` about its in-plane axes); 0 for a body fixed in place.
        swing_frequency: Natural frequency [Hz] of the tilt on its restoring spring (felts, wing
            nut, gravity; docs/kit.md).
        swing_damping: Damping ratio of the tilt [-].
        params: The parameters it was built from.
    """

    name: str
    center: np.ndarray
    normal: np.ndarray
    radius: float
    rim_radius: float
    rim_height: float
    shell_depth: float
    head_stiffness: float
    head_damping: float
    rim_stiffness: float
    rim_damping: float
    friction: float = 0.3
    friction_velocity: float = 0.05
    membrane: str = "snare"
    two_sided: bool = False
    plate_mass: float = 0.0
    swing_frequency: float = 0.0
    swing_damping: float = 0.0
    params: dict = field(default_factory=dict)

    @property
    def plate_inertia(self) -> float:
        """Moment of inertia [kg·m²] of the plate about an in-plane axis through its centre (0: fixed)."""
        return 0.25 * self.plate_mass * self.radius**2

    @property
    def plate_stiffness(self) -> float:
        """Restoring stiffness of the tilt [N·m/rad]: ``I ω²``."""
        return self.plate_inertia * (2.0 * math.pi * self.swing_frequency) ** 2

    @property
    def plate_damping(self) -> float:
        """Damping of the tilt [N·m·s/rad]: ``2 ζ I ω``."""
        return 2.0 * self.swing_damping * self.plate_inertia * 2.0 * math.pi * self.swing_frequency

    def frame(self) -> np.ndarray:
        """Head frame: rows are the in-plane axes ``u``, ``v`` and the normal, shape (3, 3), read-only.

        ``u`` is the world ``+x`` projected onto the head plane (``+y`` if the normal is along x),
        so head coordinates ``(x, y)`` and the azimuth θ follow the world's x and y for a flat drum.
        """
        return self._frame

    @functools.cached_property
    def _frame(self) -> np.ndarray:
        n = self.normal
        seed = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = seed - np.dot(seed, n) * n
        u /= np.linalg.norm(u)
        frame = np.stack([u, np.cross(n, u), n])
        frame.flags.writeable = False
        return frame

    def head_point(self, x, y) -> np.ndarray:
        """World point [m] at head coordinates ``(x, y)`` [m] on the head surface, shape (..., 3)."""
        f = self.frame()
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        return self.center + x[..., None] * f[0] + y[..., None] * f[1]

    def head_coordinates(self, points) -> np.ndarray:
        """Head coordinates ``(x, y, height above the plane)`` [m] of world ``points``, shape (..., 3)."""
        return (np.asarray(points, dtype=np.float64) - self.center) @ self.frame().T

    def gap(self, centres, tip_radius) -> tuple[np.ndarray, np.ndarray]:
        """Distance [m] from tip spheres to the drum and the surface it is measured to, for tip
        ``centres`` [m] shaped (..., 3) of radius ``tip_radius`` [m] (broadcast to (...)).

        Returns ``(gap, on_rim)``: negative gaps are penetrations, ``on_rim`` marks those closer
        to the rim than to the head. The host-side twin of the step kernel's
        ``kernels.contact.drum_gap`` (same head disk, :data:`~warp_percussion.kernels.contact.BELOW_HEAD`
        and rim torus), for checks before a run.
        """
        local = self.head_coordinates(centres)
        if self.two_sided:  # the underside is a surface like the top
            local = local * np.where(local[..., 2:] < 0, [1.0, -1.0, -1.0], 1.0)
        tip_radius = np.broadcast_to(np.asarray(tip_radius, dtype=np.float64), local.shape[:-1])
        rho = np.hypot(local[..., 0], local[..., 1])
        on_head = (rho <= self.radius) & (local[..., 2] >= -BELOW_HEAD)
        head = np.where(on_head, local[..., 2] - tip_radius, np.inf)
        ring = self.radius + self.rim_radius
        rim = np.hypot(rho - ring, local[..., 2] - self.rim_height) - self.rim_radius - tip_radius
        return np.minimum(head, rim), rim < head

    def with_(self, **changes) -> Drum:
        return replace(self, **changes)


def effective_stiffness(surface_stiffness, tip_stiffness):
    """Stiffness [N/m^1.5] of two Hertzian springs in series (``δ = (f/k₁)^⅔ + (f/k₂)^⅔``)."""
    surface = np.asarray(surface_stiffness, dtype=np.float64)
    tip = np.asarray(tip_stiffness, dtype=np.float64)
    return (surface ** (-2.0 / 3.0) + tip ** (-2.0 / 3.0)) ** -1.5


# name: (head diameter [in], rim height, shell depth, head k, head c, membrane)
_PRESETS = {
    "snare": (14.0, 0.012, 0.14, 6.0e4, 0.6, "snare"),
    "tom": (12.0, 0.012, 0.25, 4.0e4, 0.6, "tom"),
    "timpano": (26.0, 0.02, 0.55, 2.0e4, 0.8, "timpano"),
}
PRESET_NAMES = tuple(_PRESETS)

DEFAULT_CENTER = {
    "snare": (0.52, -0.08, 0.98),
    "tom": (0.52, -0.08, 1.02),
    "timpano": (0.62, -0.12, 0.86),
}
"""Default head centres [m] for the adult preset (shoulder at 1.42 m, right arm): in front of and
below the shoulder, where a relaxed stroke lands."""


def load_drum(
    preset: str = "snare",
    *,
    center=None,
    normal=(0.0, 0.0, 1.0),
    tilt: float = 0.0,
    **params,
) -> Drum:
    """Build a drum preset.

    Args:
        preset: ``snare`` (14-inch), ``tom`` (12-inch) or ``timpano`` (26-inch).
        center: Head centre [m], (3,); default: the preset's place in front of the adult preset.
        normal: Head normal before ``tilt``; default ``+z``.
        tilt: Tilt of the head toward the player [rad] (rotation about the world y axis).
        **params: Overrides of any :class:`Drum` field (``radius``, ``head_stiffness``, ...).

    Raises:
        UserError: Unknown preset or parameter, or a non-positive size or stiffness.
    """
    if preset not in _PRESETS:
        hint = difflib.get_close_matches(str(preset), PRESET_NAMES, n=1)
        raise UserError(
            f"unknown drum {preset!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
            + f"; available: {', '.join(PRESET_NAMES)}"
        )
    diameter, rim_height, depth, k, c, membrane = _PRESETS[preset]
    fields = {
        "radius": 0.5 * diameter * INCH,
        "rim_radius": 0.004,
        "rim_height": rim_height,
        "shell_depth": depth,
        "head_stiffness": k,
        "head_damping": c,
        "rim_stiffness": 1.0e6,
        "rim_damping": 0.3,
        "friction": 0.3,
        "friction_velocity": 0.05,
    }
    unknown = sorted(set(params) - set(fields))
    if unknown:
        hints = [difflib.get_close_matches(key, list(fields), n=1) for key in unknown]
        detail = ", ".join(f"{key!r}" + (f" (did you mean {h[0]!r}?)" if h else "") for key, h in zip(unknown, hints))
        raise UserError(f"unknown parameter(s) for drum {preset!r}: {detail}; known: {', '.join(sorted(fields))}")
    fields.update(params)
    for key, value in fields.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise UserError(f"drum parameter {key!r} must be a finite, non-negative number, got {value!r}")
    for key in ("radius", "head_stiffness", "rim_stiffness", "rim_radius"):
        if fields[key] <= 0:
            raise UserError(f"drum parameter {key!r} must be positive, got {fields[key]!r}")
    center = np.asarray(DEFAULT_CENTER[preset] if center is None else center, dtype=np.float64)
    normal = np.asarray(normal, dtype=np.float64)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise UserError(f"drum center must be three finite numbers [m], got {center.tolist()}")
    if normal.shape != (3,) or not np.all(np.isfinite(normal)) or np.linalg.norm(normal) < 1e-9:
        raise UserError(f"drum normal must be a non-zero 3-vector, got {normal.tolist()}")
    normal = normal / np.linalg.norm(normal)
    if tilt:
        c_, s_ = math.cos(tilt), math.sin(tilt)
        rot_y = np.array([[c_, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c_]])
        normal = rot_y.T @ normal  # tilt the far edge up: the normal leans toward the player (−x)
    return Drum(
        name=preset,
        center=center,
        normal=normal,
        membrane=membrane,
        params={"preset": preset, "center": center.tolist(), "normal": normal.tolist(), "tilt": tilt, **params},
        **{k: float(v) for k, v in fields.items()},
    )


def out_of_reach() -> Drum:
    """A snare 1 km below the world: no stick can touch it (for runs without contact)."""
    return load_drum("snare", center=(0.0, 0.0, -1000.0))
