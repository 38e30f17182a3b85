"""Characters: kinematic trees of rigid segments with joint springs, built from anthropometry.

A :class:`Character` is one variant's full description in NumPy (SI units). Many characters with
the same :class:`~warp_percussion.kernels.articulation.Topology` stack into one batched
:class:`~warp_percussion.sim.types.Model`. The ``adult`` preset is a right arm with 7 actuated DOF
holding a drumstick through a passive, spring-loaded grip fulcrum, with segment parameters from
de Leva (1996) scaled by stature and body mass.

Frames (docs/physics.md §1): world z up, x from the player toward the drum, y to the player's left. At
``q = 0`` the arm hangs straight down with the palm facing backward; each body's long axis is its
local −z.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..core.errors import UserError
from ..kernels.articulation import Topology

__all__ = [
    "ADULT_DEFAULTS",
    "ADULT_JOINTS",
    "Character",
    "DE_LEVA",
    "DRUMMER_DEFAULTS",
    "GRAVITY",
    "GRIP_FOREARM_ROTATION",
    "Joint",
    "MAX_BODY_MASS",
    "MAX_STATURE",
    "PRESETS",
    "REFERENCE_STATURE",
    "SHOULDER_HEIGHT",
    "STICK_PRESETS",
    "Stick",
    "PLAYER_IK_GAIN",
    "PLAYER_SPRING_SCALE",
    "TWO_HANDS_DEFAULTS",
    "load_character",
    "player_arm",
]

GRAVITY = np.array([0.0, 0.0, -9.81])
"""Gravity [m/s²] along world −z."""

REFERENCE_STATURE = 1.74
"""Stature [m] of the de Leva reference subject; segment lengths scale with ``stature / 1.74``."""
MAX_STATURE = 3.0
"""Largest stature accepted [m] (the tallest person measured was 2.72 m)."""
MAX_BODY_MASS = 650.0
"""Largest body mass accepted [kg]."""
SHOULDER_HEIGHT = 0.818
"""Shoulder (and sternum) height over stature [-] (de Leva's acromion height), where a preset's
position leaves z unset."""

# de Leva (1996), adult male: mass fraction, CoM fraction from proximal, radii of gyration
# (sagittal, transverse, longitudinal) as fractions of length, length [m] at 1.74 m stature.
DE_LEVA = {
    "upper_arm": (0.0271, 0.5772, (0.285, 0.269, 0.158), 0.2817),
    "forearm": (0.0162, 0.4574, (0.276, 0.265, 0.121), 0.2689),
    "hand": (0.0061, 0.7900, (0.628, 0.513, 0.401), 0.0862),
}

GRIP_FOREARM_ROTATION = {"german": 0.0, "american": math.radians(35.0), "french": math.radians(85.0)}
"""Rest forearm rotation [rad] of each grip (supination from palms-down)."""


@dataclass(frozen=True)
class Joint:
    """A revolute joint and the body it moves.

    Attributes:
        name: Joint name (also names the body it moves).
        parent: Parent body index, -1 for the fixed root.
        offset: Joint position in the parent body's frame [m], shape (3,).
        frame: Rotation from the parent body's frame to the joint frame, shape (3, 3).
        axis: Joint axis as (index 0/1/2 of the joint frame's x/y/z, sign ±1).
        actuated: Driven by the controller; a passive joint only has its spring to ``rest``.
        ks: Joint spring stiffness [N·m/rad] (the PD gain of eq. 2; for a passive joint its spring).
        kd: Joint spring damping [N·m·s/rad].
        armature: Reflected rotor inertia added to the mass matrix diagonal [kg·m²].
        damping: Passive (tissue) damping [N·m·s/rad], on top of ``kd``.
        lower: Soft anatomical lower limit [rad].
        upper: Soft anatomical upper limit [rad].
        limit_stiffness: Stiffness of the soft limit spring [N·m/rad].
        rest: Rest angle [rad]: the null-space posture of the IK and the passive spring's zero.
        mass: Body mass [kg]; 0 for a massless link between co-located joints (the shoulder's first two
            bodies, the elbow's and the wrist's first), which the dynamics skip.
        com: Body centre of mass in the body frame [m], shape (3,).
        inertia: Body inertia about its centre of mass, body axes [kg·m²], shape (3, 3).
        length: Segment length along the body's −z [m] (geometry for outputs).
        radius: Segment radius [m] (geometry for outputs).
    """

    name: str
    parent: int
    offset: np.ndarray
    frame: np.ndarray
    axis: tuple[int, int]
    actuated: bool
    ks: float
    kd: float
    armature: float
    damping: float
    lower: float
    upper: float
    limit_stiffness: float
    rest: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    length: float = 0.0
    radius: float = 0.0


@dataclass(frozen=True)
class Stick:
    """A drumstick (or mallet) carried by a body.

    Attributes:
        body: Index of the body that carries it (the fulcrum's body).
        tip: Tip centre in that body's frame [m], shape (3,).
        butt: Butt end in that body's frame [m], shape (3,).
        tip_radius: Radius of the tip sphere (a mallet's felt head) [m].
        radius: Shaft radius [m].
        hand: 0 = right, 1 = left.
        tip_stiffness: Hertzian stiffness of the tip itself [N/m^1.5] (wood: effectively rigid;
            felt: soft), in series with the drum surface's.
    """

    body: int
    tip: np.ndarray
    butt: np.ndarray
    tip_radius: float
    radius: float
    hand: int = 0
    tip_stiffness: float = 1.0e9


@dataclass(frozen=True)
class Character:
    """One variant of a percussionist: a revolute tree, its sticks, and where it stands.

    Attributes:
        name: Preset name.
        joints: The joints, parents before children.
        sticks: One stick per hand.
        root_position: World position of the root (the shoulder) [m], shape (3,).
        params: The parameters it was built from (stature, body mass, grip, ...).
    """

    name: str
    joints: tuple[Joint, ...]
    sticks: tuple[Stick, ...]
    root_position: np.ndarray
    params: dict = field(default_factory=dict)

    @property
    def dof_count(self) -> int:
        return len(self.joints)

    @property
    def hand_count(self) -> int:
        return len(self.sticks)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def actuated(self) -> np.ndarray:
        """Which DOF the controller drives, shape (dof_count,) bool."""
        return np.array([j.actuated for j in self.joints])

    @property
    def q_rest(self) -> np.ndarray:
        """Rest posture [rad], shape (dof_count,)."""
        return np.array([j.rest for j in self.joints])

    @functools.cached_property
    def topology(self) -> Topology:
        """The compile-time shape that the kernels are specialised for: computed once per character
        (batching and model building ask for it per variant), its tests on the joints' frames,
        offsets and inertias as three whole-array ones, and one shared object per structure
        (:func:`_shared_topology`)."""
        joints = self.joints
        frames = np.array([j.frame for j in joints])  # (dof, 3, 3)
        inertias = np.array([j.inertia for j in joints])
        off_diagonal = inertias * (1.0 - np.eye(3))
        return _shared_topology(Topology(
            parents=tuple(j.parent for j in joints),
            axes=tuple(j.axis for j in joints),
            actuated=tuple(j.actuated for j in joints),
            stick_bodies=tuple(s.body for s in self.sticks),
            massive=tuple(j.mass > 0.0 for j in joints),
            aligned=tuple((frames == np.eye(3)).all(axis=(1, 2)).tolist()),
            coincident=tuple((np.array([j.offset for j in joints]) == 0.0).all(axis=1).tolist()),
            principal=tuple((off_diagonal == 0.0).all(axis=(1, 2)).tolist()),
        ))

    def joint_values(self, name: str) -> np.ndarray:
        """A per-joint attribute as an array, shape (dof_count, ...)."""
        return np.array([getattr(j, name) for j in self.joints], dtype=np.float64)

    def with_joint_values(self, name: str, values) -> Character:
        """A copy with one per-joint attribute replaced (a scalar or one value per DOF): one
        ``replace`` of the character, each joint copied with :func:`_joint_with`."""
        if name not in _JOINT_VALUES:
            raise ValueError(f"with_joint_values: {name!r} is not a per-joint number; expected one of {_JOINT_VALUES}")
        values = np.broadcast_to(np.asarray(values, dtype=np.float64), (self.dof_count,)).tolist()
        return replace(self, joints=tuple(_joint_with(j, **{name: x}) for j, x in zip(self.joints, values)))

    def default_stroke_amplitude(self) -> np.ndarray:
        """Excursion [rad] of the built-in stroke: shoulder flexion, elbow and wrist lift the tip."""
        amp = np.zeros(self.dof_count)
        for name, value in (("shoulder_flexion", 0.15), ("elbow_flexion", 0.35), ("wrist_flexion", -0.5)):
            for i, joint in enumerate(self.joint_names):  # "elbow_flexion", or "left_elbow_flexion" of two arms
                if joint == name or joint.endswith("_" + name):
                    amp[i] = value
        return amp


_JOINT_VALUES = tuple(f.name for f in fields(Joint) if f.type == "float")
"""The :class:`Joint` attributes that are one number [SI] each (what :meth:`Character.with_joint_values` sets)."""


def _joint_with(joint: Joint, **values: float) -> Joint:
    """``joint`` with some of its numbers (:data:`_JOINT_VALUES`) set: its other fields copied as they
    are, not passed through ``dataclasses.replace`` (about 20 µs a joint, most of a sweep's character
    cost; ``Joint`` has no ``__post_init__`` to run and its arrays are shared, as ``replace`` shares them)."""
    copy = object.__new__(Joint)
    copy.__dict__.update(joint.__dict__, **values)
    return copy


_TOPOLOGIES: dict[Topology, Topology] = {}
"""One :class:`Topology` object per joint structure seen in this process (a handful: one per preset
and stick arrangement)."""


def _shared_topology(topology: Topology) -> Topology:
    """The one object equal to ``topology``: a sweep's thousands of characters of one structure
    share it, so grouping them by it compares one object, not eight tuples."""
    return _TOPOLOGIES.setdefault(topology, topology)


def _segment_inertia(mass: float, length: float, gyration: tuple[float, float, float]) -> np.ndarray:
    """Principal inertia [kg·m²] of a segment along −z: sagittal (x), transverse (y), long (z)."""
    return np.diag([mass * (g * length) ** 2 for g in gyration])


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


ADULT_DEFAULTS: dict = {
    "stature": 1.74,
    "body_mass": 73.0,
    "upper_arm_scale": 1.0,
    "forearm_scale": 1.0,
    "hand_scale": 1.0,
    "segment_mass_scale": 1.0,
    "shoulder_position": (0.0, 0.0, None),
    "grip": "german",
    "stick": "5A",
    "stick_length": 0.406,
    "stick_mass": 0.047,
    "stick_diameter": 0.0145,
    "tip_radius": 0.006,
    "tip_stiffness": 1.0e9,
    "grip_position": 1.0 / 3.0,
    "grip_angle": 0.25,
    "ks": (600.0, 600.0, 320.0, 400.0, 80.0, 80.0, 60.0),
    "kd": (10.0, 10.0, 5.0, 6.0, 0.8, 0.6, 0.5),
    "armature": (0.01, 0.01, 0.005, 0.005, 0.002, 0.001, 0.001),
    "damping": (0.5, 0.5, 0.3, 0.3, 0.05, 0.03, 0.03),
    "limit_stiffness": 50.0,
    "fulcrum": True,
    "fulcrum_stiffness": 10.0,
    "fulcrum_damping": 0.05,
    "fulcrum_armature": 1.0e-4,
    "rest_posture": (0.35, 0.25, 0.1, 1.45, 0.0, 0.0, 0.0),
}
"""Parameters of the ``adult`` preset and their defaults (SI units, angles in rad; per-DOF tuples
list shoulder flexion, abduction, rotation, elbow flexion, forearm rotation, wrist flexion,
wrist deviation). ``shoulder_position`` z of None puts the shoulder at 0.818 × stature.
``stick`` picks a preset of the stick fields (:data:`STICK_PRESETS`); fields given explicitly win."""

STICK_PRESETS: dict = {
    "5A": {"stick_length": 0.406, "stick_mass": 0.047, "stick_diameter": 0.0145, "tip_radius": 0.006,
           "tip_stiffness": 1.0e9},
    "mallet": {"stick_length": 0.34, "stick_mass": 0.055, "stick_diameter": 0.012, "tip_radius": 0.018,
               "tip_stiffness": 3.0e4},
}
"""Sticks: a 5A drumstick (wooden bead, rigid next to a head) and a timpani mallet (felt head)."""

ADULT_JOINTS = (
    # name, axis, lower, upper [rad]
    ("shoulder_flexion", (1, -1), -0.8, 2.6),
    ("shoulder_abduction", (0, -1), -0.4, 2.0),
    ("shoulder_rotation", (2, 1), -1.2, 1.2),
    ("elbow_flexion", (1, -1), 0.0, 2.5),
    ("forearm_rotation", (2, -1), -0.5, 1.8),
    ("wrist_flexion", (1, 1), -1.1, 1.1),
    ("wrist_deviation", (0, 1), -0.45, 0.35),
)
"""The arm's joints. Positive: flexion (forward), abduction (outward), internal rotation,
elbow flexion, supination from palms-down, wrist flexion (palm-ward), radial deviation."""


def _per_dof(params: dict, key: str, count: int) -> np.ndarray:
    value = np.asarray(params[key], dtype=np.float64)
    if value.ndim == 0:
        return np.full(count, float(value))
    if value.shape != (count,):
        raise UserError(f"character parameter {key!r}: expected a number or {count} values, got {value.tolist()}")
    return value


def _check_positive(params: dict, keys: tuple[str, ...]) -> None:
    for key in keys:
        value = params[key]
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
            raise UserError(f"character parameter {key!r} must be a positive number, got {value!r}")


def _adult(params: dict, preset: str = "adult", own_keys: tuple[str, ...] = ()) -> Character:
    """The one-armed adult; ``preset`` and its ``own_keys`` (parameters a preset built on it handles
    itself) name the preset asked for in error messages."""
    p = dict(ADULT_DEFAULTS)
    unknown = sorted(set(params) - set(p))
    if unknown:
        import difflib

        hints = [difflib.get_close_matches(k, list(p), n=1) for k in unknown]
        detail = ", ".join(f"{k!r}" + (f" (did you mean {h[0]!r}?)" if h else "") for k, h in zip(unknown, hints))
        known = sorted(set(p) - {"shoulder_position"} | set(own_keys)) if own_keys else sorted(p)
        raise UserError(f"unknown parameter(s) for character {preset!r}: {detail}; known: {', '.join(known)}")
    stick_preset = params.get("stick", p["stick"])
    if stick_preset not in STICK_PRESETS:
        raise UserError(f"character parameter 'stick' must be one of {sorted(STICK_PRESETS)}, got {stick_preset!r}")
    p.update(STICK_PRESETS[stick_preset])
    p.update(params)
    _check_positive(
        p,
        (
            "stature",
            "body_mass",
            "upper_arm_scale",
            "forearm_scale",
            "hand_scale",
            "segment_mass_scale",
            "stick_length",
            "stick_mass",
            "stick_diameter",
            "tip_radius",
            "tip_stiffness",
        ),
    )
    for key, most in (("stature", MAX_STATURE), ("body_mass", MAX_BODY_MASS)):
        if p[key] > most:
            raise UserError(f"character parameter {key!r} must be at most {most:g}, got {p[key]!r}")
    if not 0.0 < p["grip_position"] < 1.0:
        raise UserError(f"character parameter 'grip_position' must be in (0, 1), got {p['grip_position']!r}")
    if p["grip"] not in GRIP_FOREARM_ROTATION:
        raise UserError(f"character parameter 'grip' must be one of {sorted(GRIP_FOREARM_ROTATION)}, got {p['grip']!r}")
    scale = p["stature"] / REFERENCE_STATURE
    count = len(ADULT_JOINTS)
    ks, kd = _per_dof(p, "ks", count), _per_dof(p, "kd", count)
    armature, damping = _per_dof(p, "armature", count), _per_dof(p, "damping", count)
    rest = _per_dof(p, "rest_posture", count).copy()
    if "rest_posture" not in params:  # the grip sets the forearm rotation unless a posture is given
        rest[4] = GRIP_FOREARM_ROTATION[p["grip"]]
    springs = np.stack((ks, kd, armature, damping))
    bad = ~(np.isfinite(springs) & (springs >= 0.0)).all(axis=1)  # one test for the four
    if bad.any():
        k = int(np.argmax(bad))
        raise UserError(f"character parameter {('ks', 'kd', 'armature', 'damping')[k]!r} must be finite and "
                        f"non-negative, got {springs[k].tolist()}")

    def segment(key: str, length_scale: float):
        mass_fraction, com_fraction, gyration, length = DE_LEVA[key]
        length = length * scale * length_scale
        mass = mass_fraction * p["body_mass"] * p["segment_mass_scale"]
        return length, mass, np.array([0.0, 0.0, -com_fraction * length]), _segment_inertia(mass, length, gyration)

    upper_len, upper_mass, upper_com, upper_inertia = segment("upper_arm", p["upper_arm_scale"])
    fore_len, fore_mass, fore_com, fore_inertia = segment("forearm", p["forearm_scale"])
    hand_len, hand_mass, hand_com, hand_inertia = segment("hand", p["hand_scale"])
    link = (0.0, np.zeros(3), np.zeros((3, 3)))  # the massless links between co-located joints
    bodies = [
        (np.zeros(3), link, 0.0),
        (np.zeros(3), link, 0.0),
        (np.zeros(3), (upper_mass, upper_com, upper_inertia), upper_len),
        (np.array([0.0, 0.0, -upper_len]), link, 0.0),
        (np.zeros(3), (fore_mass, fore_com, fore_inertia), fore_len),
        (np.array([0.0, 0.0, -fore_len]), link, 0.0),
        (np.zeros(3), (hand_mass, hand_com, hand_inertia), hand_len),
    ]
    radii = np.array([0.0, 0.0, 0.045, 0.0, 0.035, 0.0, 0.025]) * scale
    joints = []
    for i, ((name, axis, lower, upper), (offset, (mass, com, inertia), length)) in enumerate(zip(ADULT_JOINTS, bodies)):
        joints.append(
            Joint(
                name=name,
                parent=i - 1,
                offset=offset,
                frame=np.eye(3),
                axis=axis,
                actuated=True,
                ks=float(ks[i]),
                kd=float(kd[i]),
                armature=float(armature[i]),
                damping=float(damping[i]),
                lower=lower,
                upper=upper,
                limit_stiffness=float(p["limit_stiffness"]),
                rest=float(rest[i]),
                mass=float(mass),
                com=com,
                inertia=inertia,
                length=float(length),
                radius=float(radii[i]),
            )
        )
    # The stick: along its body's −z, held at grip_position from the butt, yawed toward the thumb.
    length, mass = p["stick_length"], p["stick_mass"]
    grip_point = np.array([-0.3 * radii[6], 0.0, -0.75 * hand_len])
    tip = np.array([0.0, 0.0, -(1.0 - p["grip_position"]) * length])
    butt = np.array([0.0, 0.0, p["grip_position"] * length])
    stick_com = 0.5 * (tip + butt)
    radius = 0.5 * p["stick_diameter"]
    stick_inertia = np.diag([mass * length**2 / 12.0, mass * length**2 / 12.0, 0.5 * mass * radius**2])
    stick_frame = _rot_x(p["grip_angle"])
    if p["fulcrum"]:
        joints.append(
            Joint(
                name="fulcrum",
                parent=6,
                offset=grip_point,
                frame=stick_frame,
                axis=(1, 1),
                actuated=False,
                ks=float(p["fulcrum_stiffness"]),
                kd=0.0,
                armature=float(p["fulcrum_armature"]),
                damping=float(p["fulcrum_damping"]),
                lower=-0.6,
                upper=0.6,
                limit_stiffness=float(p["limit_stiffness"]),
                rest=0.0,
                mass=float(mass),
                com=stick_com,
                inertia=stick_inertia,
                length=float(length),
                radius=float(radius),
            )
        )
        stick = Stick(body=7, tip=tip, butt=butt, tip_radius=p["tip_radius"], radius=radius,
                      tip_stiffness=p["tip_stiffness"])
    else:
        # rigidly held: fold the stick into the hand body
        to_hand = lambda x: grip_point + stick_frame @ x  # noqa: E731
        hand = joints[6]
        total = hand.mass + mass
        com = (hand.mass * hand.com + mass * to_hand(stick_com)) / total

        def shifted(m, inertia, c):
            d = c - com
            return inertia + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))

        inertia = shifted(hand.mass, hand.inertia, hand.com) + shifted(
            mass, stick_frame @ stick_inertia @ stick_frame.T, to_hand(stick_com)
        )
        joints[6] = replace(hand, mass=total, com=com, inertia=inertia)
        stick = Stick(body=6, tip=to_hand(tip), butt=to_hand(butt), tip_radius=p["tip_radius"], radius=radius,
                      tip_stiffness=p["tip_stiffness"])
    shoulder = list(p["shoulder_position"])
    if shoulder[2] is None:
        shoulder[2] = SHOULDER_HEIGHT * p["stature"]
    return Character(
        name="adult",
        joints=tuple(joints),
        sticks=(stick,),
        root_position=np.asarray(shoulder, dtype=np.float64),
        params={k: (list(v) if isinstance(v, tuple) else v) for k, v in p.items()},
    )


TWO_HANDS_DEFAULTS: dict = {
    "shoulder_half_width": 0.18,
    "sternum_position": (0.0, -0.08, None),
    "rest_posture": (0.35, 0.25, 0.3, 1.45, 0.0, 0.0, 0.0),
}
"""Parameters of ``adult_two_hands`` beyond :data:`ADULT_DEFAULTS` (which both arms share):
``shoulder_half_width`` [m at 1.74 m stature, scaled with it] from the sternum (the root) to each
shoulder; ``sternum_position`` [m] (z of None: 0.818 × stature), centred on the default snare;
and a rest posture turned inward (shoulder internal rotation) so the tips meet over the head."""

_MIRROR = np.diag([1.0, -1.0, 1.0])
"""Reflection through the body's sagittal (x–z) plane: turns the right arm into the left."""


def _mirrored(joint: Joint, parent_shift: int, name: str) -> Joint:
    """``joint`` reflected through the x–z plane, with the same positive sense of every angle.

    Points and offsets map by ``M = diag(1, −1, 1)``, frames and inertias by ``M R M``. A rotation
    axis is a pseudo-vector (``M Rot(a, q) M = Rot(−M a, q)``): axes along x or z flip sign, y stays.
    """
    index, sign = joint.axis
    return replace(
        joint,
        name=name,
        parent=joint.parent + parent_shift if joint.parent >= 0 else -1,
        offset=_MIRROR @ joint.offset,
        frame=_MIRROR @ joint.frame @ _MIRROR,
        axis=(index, sign if index == 1 else -sign),
        com=_MIRROR @ joint.com,
        inertia=_MIRROR @ joint.inertia @ _MIRROR,
    )


def _adult_two_hands(params: dict) -> Character:
    """Both arms of the adult preset, each with its stick and fulcrum, rooted at the sternum.

    The right arm (hand 0) comes first (DOF 0..n−1), then its mirror image, the left arm (hand 1),
    with the left shoulder at +y. Joint names carry a ``right_`` / ``left_`` prefix.
    """
    if "shoulder_position" in params:
        raise UserError("character 'adult_two_hands' places its shoulders from 'sternum_position' and "
                        "'shoulder_half_width'; 'shoulder_position' is the one-armed preset's")
    p = {**TWO_HANDS_DEFAULTS, **params}
    arm_params = {k: v for k, v in p.items() if k not in ("shoulder_half_width", "sternum_position")}
    right = _adult(arm_params, preset="adult_two_hands", own_keys=tuple(TWO_HANDS_DEFAULTS))
    _check_positive(p, ("shoulder_half_width",))
    half_width = p["shoulder_half_width"] * p["stature"] / REFERENCE_STATURE
    shoulder = np.array([0.0, -half_width, 0.0])
    n = right.dof_count
    right_joints = [replace(j, name="right_" + j.name) for j in right.joints]
    right_joints[0] = replace(right_joints[0], offset=shoulder)
    left_joints = [_mirrored(j, n, "left_" + j.name[len("right_"):]) for j in right_joints]
    (stick,) = right.sticks
    left_stick = replace(stick, body=stick.body + n, tip=_MIRROR @ stick.tip, butt=_MIRROR @ stick.butt, hand=1)
    sternum = list(p["sternum_position"])
    if sternum[2] is None:
        sternum[2] = SHOULDER_HEIGHT * p["stature"]
    return Character(
        name="adult_two_hands",
        joints=tuple(right_joints + left_joints),
        sticks=(stick, left_stick),
        root_position=np.asarray(sternum, dtype=np.float64),
        params={**{k: v for k, v in right.params.items() if k != "shoulder_position"},
                "shoulder_half_width": p["shoulder_half_width"], "sternum_position": sternum},
    )


PLAYER_IK_GAIN = {"preset": 1.0, "trained": 4.0, "capture": 8.0}
"""DLS IK gain λ of each ``control.player`` (its default ``control.ik_gain``): a trained player's stiffer
arm takes λ = 4, which closes most of its springs' lag (strikes within ~3 ms and ~3 mm of the
reference's on french-legato); the capture player λ = 8 (captured strokes meet the head at their
captured normal speed, 0.15-2 m/s, only from a well-damped loop)."""

PLAYER_SPRING_SCALE = {
    "preset": {"ks": 1.0, "kd": 1.0},
    "trained": {"ks": 4.0, "kd": 2.0},
    # the trained damping ratio at the capture gain: ζ ∝ kd / √(λ·ks)
    "capture": {"ks": 4.0, "kd": 2.0 * math.sqrt(PLAYER_IK_GAIN["capture"] / PLAYER_IK_GAIN["trained"])},
}
"""Factors on the preset's joint stiffness and damping (actuated joints) of each ``control.player``:

* ``preset``: the character's own springs.
* ``trained``: a trained player's arm, stiffness ×4 and damping ×2 (the joint loop's damping ratio
  kept). With λ = 4 the hybrid loop's stiffness is λ·ks, so its damping ratio is half the preset's.
* ``capture``: the trained stiffness with λ = 8 (the default for captured references) and damping
  ×2√2, so that the hybrid loop keeps the trained player's damping ratio at twice its gain
  (ζ ∝ kd / √(λ·ks)). Captured strokes meet the head at 0.15-2 m/s along the normal; with the
  trained springs at λ = 4 the tip rings after each rebound (a period of about 30 ms) and meets
  the head at 0.15-1.75 × the captured normal speed (the capture-like takes of
  tests/mocap/test_captured_gestures.py); with these, 0.90-1.21 × and 5-7 mm RMS away from the
  contacts (README, "Captured gestures"). Joint mode gets the same springs, which damp its loop
  more than the preset's.
"""


def player_arm(character: Character, player: str, *, keep: tuple[str, ...] = ()) -> Character:
    """``character`` with the springs of ``player`` (:data:`PLAYER_SPRING_SCALE`), except the ``keep`` ones:
    each actuated joint copied once with all its factors, the passive ones kept (one ``replace``)."""
    factors = {key: factor for key, factor in PLAYER_SPRING_SCALE[player].items() if key not in keep and factor != 1.0}
    if not factors:
        return character
    joints = tuple(_joint_with(j, **{key: factor * getattr(j, key) for key, factor in factors.items()}) if j.actuated
                   else j for j in character.joints)
    return replace(character, joints=joints)


def load_character(name: str = "adult", *, stature: float = 1.74, body_mass: float = 73.0, **params) -> Character:
    """Build a character preset.

    Args:
        name: Preset name (see :data:`PRESETS`).
        stature: Standing height [m]; segment lengths scale with ``stature / 1.74``.
        body_mass: Body mass [kg]; segment masses are de Leva fractions of it.
        **params: Any other preset parameter (see :data:`ADULT_DEFAULTS`), e.g. ``grip="french"``,
            ``ks=[...]`` (per DOF [N·m/rad]), ``forearm_scale=1.1``.

    Raises:
        UserError: Unknown preset or parameter, or a non-positive length or mass.
    """
    if name not in PRESETS:
        import difflib

        hint = difflib.get_close_matches(name, list(PRESETS), n=1)
        raise UserError(
            f"unknown character {name!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
            + f"; available: {', '.join(sorted(PRESETS))}"
        )
    return PRESETS[name]({"stature": stature, "body_mass": body_mass, **params})


DRUMMER_DEFAULTS: dict = {
    "sternum_position": (0.0, 0.0, 1.12),
    "right_pedal": (0.50, -0.12, 0.10),
    "left_pedal": (0.22, 0.30, 0.08),
    "beater_length": 0.20,
    "beater_mass": 0.25,
    "beater_radius": 0.03,
    "beater_stiffness": 4.0e5,
    "lever_length": 0.24,
    "lever_mass": 0.4,
    "foot_ks": 60.0,
    "foot_kd": 0.8,
    "foot_inertia": 0.04,
    "right_foot_rest": -0.55,
    "left_foot_rest": -0.20,
}
"""Parameters of ``drummer`` beyond ``adult_two_hands``'s: a seated player (sternum 1.12 m above the
floor) with a kick pedal under the right foot and a hi-hat pedal under the left (docs/kit.md).

* ``right_pedal``: the kick pedal's axle [m] (world); its beater, ``beater_length`` [m] long with a
  felt ball of ``beater_radius`` [m] and stiffness ``beater_stiffness`` [N/m^1.5], turns about the
  world y axis (positive: toward the kick's head, +x), upright at 0 rad, at rest ``right_foot_rest``.
* ``left_pedal``: the hi-hat pedal's heel hinge [m]; its footboard, ``lever_length`` [m] long toward
  +x, turns about the world y axis (positive: toe down, closing the hi-hat), level at 0 rad, at rest
  ``left_foot_rest`` (toe up: the hi-hat open).
* ``foot_ks``, ``foot_kd``: the ankles' PD springs [N·m/rad], [N·m·s/rad] (eq. 2, as the arms').
* ``foot_inertia``: the foot's and footboard's inertia about the pedal's axle [kg·m²], on top of the
  beater's or lever's own (an armature of the joint): a beater driven by a foot hits with the foot's
  momentum, not only its own 0.25 kg."""


def _pedal(name: str, hinge: np.ndarray, root: np.ndarray, tip: np.ndarray, mass: float, p: dict, rest: float,
           lower: float, upper: float) -> Joint:
    """A one-DOF pedal about the world y axis at ``hinge`` [m], its body a thin rod to ``tip`` (body frame)."""
    length = float(np.linalg.norm(tip))
    end = mass * length**2 / 3.0  # about an axis across the rod, through its end
    inertia = np.diag([1.0e-5, end, end] if tip[0] != 0.0 else [end, end, 1.0e-5])  # small about the rod's own axis
    return Joint(name=name, parent=-1, offset=hinge - root, frame=np.eye(3), axis=(1, 1), actuated=True,
                 ks=float(p["foot_ks"]), kd=float(p["foot_kd"]), armature=float(p["foot_inertia"]), damping=0.05,
                 lower=lower, upper=upper, limit_stiffness=float(p["limit_stiffness"]), rest=rest, mass=mass,
                 com=0.5 * tip, inertia=inertia, length=length, radius=0.01)


def _drummer(params: dict) -> Character:
    """A seated drummer: ``adult_two_hands`` (hands 0 and 1) and two feet on pedals (hands 2 and 3).

    Joints: the right arm's, the left arm's, then ``right_foot`` (the kick pedal's beater) and
    ``left_foot`` (the hi-hat's footboard). Each foot's "stick" is what strikes: the beater's felt
    ball, and the footboard's toe, whose contact with its stop is the hi-hat's two cymbals closing.
    """
    p = {**DRUMMER_DEFAULTS, "limit_stiffness": ADULT_DEFAULTS["limit_stiffness"], **params}
    own = set(DRUMMER_DEFAULTS)
    arms = load_character("adult_two_hands", **{k: v for k, v in params.items() if k not in own},
                          sternum_position=p["sternum_position"])
    _check_positive(p, ("beater_length", "beater_mass", "beater_radius", "beater_stiffness", "lever_length",
                        "lever_mass", "foot_ks", "foot_inertia"))
    root = arms.root_position
    pedals = {}
    for key in ("right_pedal", "left_pedal"):
        value = np.asarray(p[key], dtype=np.float64)
        if value.shape != (3,) or not np.all(np.isfinite(value)):
            raise UserError(f"character parameter {key!r} must be three finite numbers [m], got {p[key]!r}")
        pedals[key] = value
    n = arms.dof_count
    beater_tip = np.array([0.0, 0.0, p["beater_length"]])
    toe = np.array([p["lever_length"], 0.0, 0.0])
    feet = (
        _pedal("right_foot", pedals["right_pedal"], root, beater_tip, p["beater_mass"], p,
               float(p["right_foot_rest"]), -1.0, 0.4),
        _pedal("left_foot", pedals["left_pedal"], root, toe, p["lever_mass"], p, float(p["left_foot_rest"]),
               -0.5, 0.3),
    )
    sticks = arms.sticks + (
        Stick(body=n, tip=beater_tip, butt=np.zeros(3), tip_radius=float(p["beater_radius"]), radius=0.005, hand=2,
              tip_stiffness=float(p["beater_stiffness"])),
        Stick(body=n + 1, tip=toe, butt=np.zeros(3), tip_radius=0.01, radius=0.02, hand=3, tip_stiffness=1.0e9),
    )
    return Character(name="drummer", joints=arms.joints + feet, sticks=sticks, root_position=root,
                     params={**arms.params, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in p.items()
                                                if k in own}})


PRESETS = {"adult": _adult, "adult_two_hands": _adult_two_hands, "drummer": _drummer}
"""Character presets by name; each takes a dict of parameters."""
