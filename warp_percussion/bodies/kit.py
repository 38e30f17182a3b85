"""Kits: the pieces a drummer plays, placed around the player, and the map from MIDI velocity to
impact speed (docs/kit.md).

A kit is data (TOML, beside the scenarios in ``scenarios/kits/``). Each piece is a contact body of
the step kernel: a drum (a head disk and its rim, :class:`~warp_percussion.bodies.drum.Drum`), a
cymbal (a rigid plate: the same disk, with its edge as a thin "rim") or a pedal's stop (the hi-hat's
two cymbals closing under the left foot). The player is the ``drummer`` character (two arms with
sticks, two feet on pedals) placed by the kit.

World frame as everywhere: x from the player toward the kit, y to the player's left, z up.
"""

from __future__ import annotations

import difflib
import math

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..score.notemap import ARTICULATIONS
from ..score.notes import LIMBS
from .character import Character, load_character
from .drum import Drum

__all__ = ["ARTICULATIONS", "HANDS", "KIND_NAMES", "KIT_DIR", "LIMBS", "Kit", "Piece", "SpeedMap", "Sticking",
           "kit_names", "load_kit"]

KIT_DIR = Path(str(resources.files("warp_percussion.scenarios") / "kits"))
"""Where the bundled kits live (``scenarios/kits/*.toml``; installed inside the package)."""

KIND_NAMES = ("drum", "plate", "kick", "stop")
"""Kinds of piece: a drum struck from above, a cymbal (plate), the kick (struck by the right foot's
beater) and a pedal stop (the hi-hat's cymbals closing, struck by the left foot)."""

REACH_MARGIN = 0.95
"""A hand reaches a strike point no farther from its shoulder than this share of its straight arm's length."""

_PLACE = {"head": 0.25, "rim": 0.92, "cross_stick": 0.85, "bow": 0.6, "edge": 0.93, "bell": 0.12, "open": 0.6,
          "closed": 0.6, "open_edge": 0.93, "closed_edge": 0.93, "pedal": 0.0, "kick": 0.0}
"""Default strike place of each articulation: radius as a fraction of the piece's radius, on the
side of the piece facing the player."""


@dataclass(frozen=True)
class SpeedMap:
    """Monotonic map from MIDI velocity (1–127) to impact speed [m/s] along the piece's normal:
    ``v = slowest + (fastest − slowest) · ((velocity − 1) / 126) ** exponent``."""

    slowest: float = 0.7
    fastest: float = 8.0
    exponent: float = 1.3

    def speed(self, velocity) -> np.ndarray:
        """Impact speed [m/s] of MIDI ``velocity`` (any shape; clipped to 1–127)."""
        u = (np.clip(np.asarray(velocity, dtype=np.float64), 1.0, 127.0) - 1.0) / 126.0
        return self.slowest + (self.fastest - self.slowest) * u**self.exponent

    def velocity(self, speed) -> np.ndarray:
        """The inverse: MIDI velocity (float, 1–127) of impact ``speed`` [m/s] (clipped to the map's range)."""
        u = (np.clip(np.asarray(speed, dtype=np.float64), self.slowest, self.fastest) - self.slowest) / (
            self.fastest - self.slowest)
        return 1.0 + 126.0 * u ** (1.0 / self.exponent)


@dataclass(frozen=True)
class Piece:
    """One piece of a kit.

    Attributes:
        name: The piece's name in tables (``snare``, ``hihat``, ...).
        kind: One of :data:`KIND_NAMES`.
        drum: Its contact geometry and law (a plate's "rim" is its edge).
        sound: Sound preset of :mod:`warp_percussion.sound` for this piece.
        limbs: Limbs that may strike it (indices into :data:`LIMBS`).
        speeds: Its velocity → impact speed map.
        reports_as: The piece its strikes are reported as (the hi-hat pedal's stop reports ``hihat``).
        pitch: MIDI pitch range (low, high) of a tuned drum (timpani), else None.
        places: Strike place of an articulation as a fraction of the radius, where it differs from the
            default (:data:`_PLACE`): a timpanist plays a hand's breadth in from the rim.
    """

    name: str
    kind: str
    drum: Drum
    sound: str
    limbs: tuple[int, ...]
    speeds: SpeedMap = field(default_factory=SpeedMap)
    reports_as: str = ""
    pitch: tuple[int, int] | None = None
    places: dict = field(default_factory=dict)

    @property
    def reported(self) -> str:
        return self.reports_as or self.name

    def strike_point(self, articulation: str) -> np.ndarray:
        """World point [m] on the surface where ``articulation`` lands on a drum or plate: on the
        radius toward the player, at :data:`_PLACE`'s fraction of the radius."""
        d = self.drum
        toward = -np.array([d.center[0], d.center[1], 0.0])  # horizontally, from the piece to the player
        toward -= np.dot(toward, d.normal) * d.normal
        toward /= max(np.linalg.norm(toward), 1e-9)
        return d.center + self.places.get(articulation, _PLACE.get(articulation, 0.25)) * d.radius * toward


HANDS = LIMBS[:2]
"""The limbs that hold sticks: ``right_hand``, ``left_hand``."""


@dataclass(frozen=True)
class Sticking:
    """A kit's sticking rules, its ``[sticking]`` table (docs/sticking.md "The kit's rules"); the
    defaults are the right-handed player's of :func:`~warp_percussion.performance.sticking.assign_limbs`.

    Attributes:
        lead_hand: The hand that crosses over to the hi-hat (the other plays the snare), one of :data:`HANDS`.
        limbs: A limb name for every note of a kit piece (key ``PIECE``) or of one articulation of it
            (``PIECE.ARTICULATION``, which wins over ``PIECE``), as a note list's ``limb`` column names
            one per note (the column wins over the kit).
        min_interval: Least time [s] between two single strokes of one hand.
        double_interval: Least time [s] between the two strokes of a double (≤ ``min_interval``;
            equal: no doubles).
        foot_interval: Least time [s] between two strokes of a foot.
        far: |side| [m] beyond which a piece is far left or far right, for the crossing rule.
        travel_speed: Fastest a hand moves across the kit [m/s].
    """

    lead_hand: str = "right_hand"
    limbs: dict = field(default_factory=dict)
    min_interval: float = 0.1
    double_interval: float = 0.06
    foot_interval: float = 0.045
    far: float = 0.2
    travel_speed: float = 5.0

    def limb_for(self, piece: np.ndarray, articulation: np.ndarray) -> np.ndarray:
        """The rules' limb name per note (None where no rule names one), for kit piece names (n,) and
        articulations (n,) (object arrays): (n,) object."""
        out = np.full(len(piece), None, dtype=object)
        for key in sorted(self.limbs, key=lambda k: "." in k):  # a piece's rule, then its articulations'
            name, _, art = key.partition(".")
            out[(piece == name) & ((articulation == art) if art else True)] = self.limbs[key]
        return out

    def mirrored(self) -> Sticking:
        """The left-handed player's rules: every hand named swapped for the other."""
        swap = dict(zip(HANDS, HANDS[::-1]))
        return replace(self, lead_hand=swap[self.lead_hand], limbs={k: swap.get(v, v) for k, v in self.limbs.items()})


@dataclass(frozen=True)
class Kit:
    """A kit and the player it is placed for.

    Attributes:
        name: Preset name or file.
        pieces: The pieces, in the kernel's piece order.
        character: The drummer (two hands, two feet), placed for this kit.
        mallets: Whether the hands hold timpani mallets instead of sticks.
        source: The TOML file it was read from.
        sticking: Its sticking rules (``[sticking]``).
    """

    name: str
    pieces: tuple[Piece, ...]
    character: Character
    mallets: bool = False
    source: str = ""
    sticking: Sticking = field(default_factory=Sticking)

    @property
    def piece_count(self) -> int:
        return len(self.pieces)

    @property
    def piece_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.pieces)

    @property
    def reported_names(self) -> tuple[str, ...]:
        """Distinct piece names as tables report them (the hi-hat's stop folds into ``hihat``), in kit order."""
        return tuple(dict.fromkeys(p.reported for p in self.pieces))

    def index(self, name: str) -> int:
        return self.piece_names.index(name)

    def drums(self) -> tuple[Drum, ...]:
        return tuple(p.drum for p in self.pieces)

    def reachable(self, piece: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Which limbs can strike each note, (n, 4) bool: a limb the piece allows (:attr:`Piece.limbs`)
        and, for a hand, a strike point within :data:`REACH_MARGIN` of the arm's length (shoulder to
        stick tip, the arm straight) from its shoulder."""
        allowed = np.array([[k in p.limbs for k in range(len(LIMBS))] for p in self.pieces])[piece]
        c = self.character
        for hand in (0, 1):
            stick = c.sticks[hand]
            chain = c.topology.ancestors(stick.body)
            shoulder = c.root_position + c.joints[chain[-1]].offset
            length = sum(float(np.linalg.norm(c.joints[b].offset)) for b in chain[:-1]) + float(
                np.linalg.norm(stick.tip))
            allowed[:, hand] &= np.linalg.norm(point - shoulder, axis=1) <= REACH_MARGIN * length
        return allowed

    def strike_points(self, piece: np.ndarray, articulation: np.ndarray) -> np.ndarray:
        """World points [m] where notes land, for piece indices (n,) and articulations (n,): shape (n, 3).

        The feet strike where their pedals put them: the kick's beater ball where its arc meets the
        head (the beater upright), the hi-hat's footboard toe level on its stop.
        """
        out = np.zeros((len(piece), 3))
        for k, p in enumerate(self.pieces):  # a loop over the kit's pieces, each note in whole arrays
            mine = piece == k
            if not mine.any():
                continue
            if p.kind in ("kick", "stop"):
                foot = 2 if p.kind == "kick" else 3
                stick = self.character.sticks[foot]
                joint = self.character.joints[stick.body]
                point = self.character.root_position + joint.offset + stick.tip  # the pedal at 0 rad
                out[mine] = point - np.dot(point - p.drum.center, p.drum.normal) * p.drum.normal
            else:
                arts = articulation[mine]
                for art in np.unique(arts):
                    out[np.flatnonzero(mine)[arts == art]] = p.strike_point(str(art))
        return out

    def mirrored(self) -> Kit:
        """The left-handed kit: every piece and pedal reflected through the x–z plane, the hands'
        limbs swapped, in the pieces and the sticking rules (the left hand leads). The feet keep
        their pedals: the kick's beater (``right_foot``, hand 2) and the hi-hat's footboard
        (``left_foot``, hand 3) are the same bodies, now on the other side."""
        swap = {0: 1, 1: 0, 2: 2, 3: 3}
        pieces = tuple(replace(p, drum=_mirror_drum(p.drum), limbs=tuple(swap[k] for k in p.limbs))
                       for p in self.pieces)
        flip = np.array([1.0, -1.0, 1.0])
        params = {k: v for k, v in self.character.params.items() if k != "preset"}
        for key in ("sternum_position", "right_pedal", "left_pedal"):  # every other setting kept
            params[key] = list(np.asarray(params[key], dtype=np.float64) * flip)
        character = load_character("drummer", **params)
        return replace(self, name=self.name + " (left-handed)", pieces=pieces, character=character,
                       sticking=self.sticking.mirrored())


def _mirror_drum(drum: Drum) -> Drum:
    flip = np.array([1.0, -1.0, 1.0])
    return replace(drum, center=drum.center * flip, normal=drum.normal * flip)


def kit_names() -> list[str]:
    """The bundled kits."""
    return sorted(p.stem for p in KIT_DIR.glob("*.toml"))


_PIECE_KEYS = {"kind", "sound", "center", "diameter", "tilt", "normal", "rim_height", "rim_radius",
               "shell_depth", "head_stiffness", "head_damping", "rim_stiffness", "rim_damping", "friction", "limbs",
               "speed", "reports_as", "pitch", "places", "mass", "swing_frequency", "swing_damping"}
_SWING_KEYS = ("mass", "swing_frequency", "swing_damping")
"""A plate's tilt on its stand (docs/kit.md, "Cymbals that swing")."""
PLATE_AREAL_DENSITY = 9.7
"""Default mass per area of a plate [kg/m²]: B20 bronze (8.8 g/cm³) 1.1 mm thick on average (a 16"
crash 1.26 kg, a 20" ride 1.97 kg)."""
SWING_FREQUENCY = 1.5
"""Default natural frequency [Hz] of a plate rocking on its stand's felt."""
SWING_DAMPING = 0.08
"""Default damping ratio of the rocking [-] (a swing dies away over a few seconds)."""
MAX_SWING_FREQUENCY = 100.0
"""Stiffest swing [Hz] a kit may give a plate: the kernel's explicit spring is stable below
``1 / (π dt)`` (318 Hz at 1 ms steps); a stiffer plate is as good as fixed."""
_KIND_DEFAULTS = {
    # rim_height, rim_radius, shell depth, head k, head c, rim k, rim c, friction
    "drum": (0.012, 0.004, 0.2, 5.0e4, 0.6, 1.0e6, 0.3, 0.3),
    "kick": (0.015, 0.006, 0.40, 3.0e4, 0.6, 1.0e6, 0.3, 0.3),
    "plate": (0.0, 0.003, 0.002, 2.0e6, 0.3, 2.0e6, 0.3, 0.2),
    "stop": (0.0, 0.003, 0.01, 1.0e6, 0.5, 1.0e6, 0.5, 0.3),
}
_KIT_KEYS = {"name", "description", "mallets", "character", "pieces", "sticking"}


def load_kit(name_or_path: str = "rock", *, left_handed: bool = False, **character) -> Kit:
    """Read a kit: a bundled name (:func:`kit_names`) or a TOML file.

    Args:
        name_or_path: ``rock``, ``timpani``, ``snare`` or a path to a kit TOML (docs/kit.md).
        left_handed: Mirror the kit and the player.
        **character: Overrides of the drummer's parameters (``stature``, ``body_mass``, ...).

    Raises:
        UserError: Unknown kit, unreadable file, or a bad key or value (naming the file and key).
    """
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = KIT_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            hint = difflib.get_close_matches(str(name_or_path), kit_names(), n=1)
            raise UserError(f"unknown kit {name_or_path!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                            + f"; available: {', '.join(kit_names())}, or a .toml file")
    if not path.is_file():
        raise UserError(f"{path}: kit file does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise UserError(f"{path}: not a valid TOML kit file ({e})") from None
    kit = _kit_from_dict(data, path, character)
    return kit.mirrored() if left_handed else kit


def _kit_from_dict(data: dict, path: Path, overrides: dict) -> Kit:
    where = str(path)
    unknown = sorted(set(data) - _KIT_KEYS)
    if unknown:
        raise UserError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(_KIT_KEYS))}")
    pieces_data = data.get("pieces")
    if not isinstance(pieces_data, dict) or not pieces_data:
        raise UserError(f"{where}: expected a [pieces.NAME] table for each piece")
    mallets = bool(data.get("mallets", False))
    character_params = dict(data.get("character", {}))
    if mallets:
        character_params.setdefault("stick", "mallet")
    character_params.update(overrides)
    character = load_character("drummer", **character_params)
    pieces = tuple(_piece(name, spec, f"{where}: pieces.{name}") for name, spec in pieces_data.items())
    return Kit(name=str(data.get("name", path.stem)), pieces=pieces, character=character, mallets=mallets,
               source=where, sticking=_sticking(data.get("sticking", {}), f"{where}: sticking", pieces))


def _sticking(spec, where: str, pieces: tuple[Piece, ...]) -> Sticking:
    """The ``[sticking]`` table: :class:`Sticking`'s fields, every value checked against the kit's pieces."""
    if not isinstance(spec, dict):
        raise UserError(f"{where}: expected a table")
    known = {f.name for f in fields(Sticking)}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise UserError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    lead = spec.get("lead_hand", Sticking.lead_hand)
    if lead not in HANDS:
        raise UserError(f"{where}.lead_hand: expected one of {', '.join(HANDS)}, got {lead!r}")
    times = {f.name: _number(spec, f.name, f.default, where, positive=True)  # its numbers (as the speed map's)
             for f in fields(Sticking) if f.type == "float"}
    if times["double_interval"] > times["min_interval"]:
        raise UserError(f"{where}.double_interval: expected at most min_interval ({times['min_interval']} s), "
                        f"got {times['double_interval']}")
    rules = spec.get("limbs", {})
    if not isinstance(rules, dict):
        raise UserError(f"{where}.limbs: expected a table of PIECE = limb or PIECE = {{ ARTICULATION = limb }}")
    by_name = {p.name: p for p in pieces}
    limbs = {}
    for name, rule in rules.items():
        if name not in by_name:
            raise UserError(f"{where}.limbs.{name}: no such piece; the kit has {', '.join(by_name)}")
        allowed = [LIMBS[k] for k in by_name[name].limbs]
        for art, limb in (rule.items() if isinstance(rule, dict) else [("", rule)]):
            key = f"{name}.{art}" if art else name
            if art and art not in ARTICULATIONS:
                raise UserError(f"{where}.limbs.{key}: unknown articulation; expected one of "
                                f"{', '.join(ARTICULATIONS)}")
            if limb not in allowed:
                raise UserError(f"{where}.limbs.{key}: expected a limb that may strike {name} "
                                f"({', '.join(allowed)}), got {limb!r}")
            limbs[key] = limb
    return Sticking(lead_hand=lead, limbs=limbs, **times)


def _vector(value, where: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64) if isinstance(value, (list, tuple)) else None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise UserError(f"{where}: expected three finite numbers [m], got {value!r}")
    return v


def _number(spec: dict, key: str, default: float, where: str, *, positive: bool = False) -> float:
    value = spec.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0 or (
            positive and value <= 0):
        raise UserError(f"{where}.{key}: expected a {'positive' if positive else 'non-negative'} number, got {value!r}")
    return float(value)


def _piece(name: str, spec: dict, where: str) -> Piece:
    if not isinstance(spec, dict):
        raise UserError(f"{where}: expected a table")
    unknown = sorted(set(spec) - _PIECE_KEYS)
    if unknown:
        raise UserError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(_PIECE_KEYS))}")
    kind = spec.get("kind", "drum")
    if kind not in KIND_NAMES:
        raise UserError(f"{where}.kind: expected one of {', '.join(KIND_NAMES)}, got {kind!r}")
    rim_h, rim_r, depth, hk, hc, rk, rc, mu = _KIND_DEFAULTS[kind]
    if "center" not in spec or "diameter" not in spec:
        raise UserError(f"{where}: 'center' [m] and 'diameter' [m] are required")
    center = _vector(spec["center"], f"{where}.center")
    normal = _vector(spec.get("normal", [0.0, 0.0, 1.0]), f"{where}.normal")
    if np.linalg.norm(normal) < 1e-9:
        raise UserError(f"{where}.normal: must not be zero")
    normal = normal / np.linalg.norm(normal)
    tilt = math.radians(_number(spec, "tilt", 0.0, where))
    if tilt:  # lean the piece's normal toward the player, about the horizontal axis across the line to it
        toward = -np.array([center[0], center[1], 0.0])
        toward /= max(np.linalg.norm(toward), 1e-9)
        normal = math.cos(tilt) * normal + math.sin(tilt) * toward
        normal /= np.linalg.norm(normal)
    limbs_spec = spec.get("limbs", ["right_foot"] if kind == "kick" else ["left_foot"] if kind == "stop"
                          else ["right_hand", "left_hand"])
    if not isinstance(limbs_spec, list) or not limbs_spec or any(x not in LIMBS for x in limbs_spec):
        raise UserError(f"{where}.limbs: expected a list of {', '.join(LIMBS)}, got {limbs_spec!r}")
    speed = spec.get("speed", {})
    if not isinstance(speed, dict) or set(speed) - {"slowest", "fastest", "exponent"}:
        raise UserError(f"{where}.speed: expected a table with slowest, fastest [m/s] and exponent, got {speed!r}")
    speeds = SpeedMap(**{f.name: _number(speed, f.name, f.default, f"{where}.speed", positive=True)
                         for f in fields(SpeedMap)})
    if speeds.fastest <= speeds.slowest:
        raise UserError(f"{where}.speed: fastest ({speeds.fastest}) must exceed slowest ({speeds.slowest})")
    pitch = spec.get("pitch")
    if pitch is not None:
        if (not isinstance(pitch, list) or len(pitch) != 2 or not all(isinstance(x, int) and 0 <= x <= 127 for x in pitch)
                or pitch[0] > pitch[1]):
            raise UserError(f"{where}.pitch: expected [low, high] MIDI notes, got {pitch!r}")
        pitch = (int(pitch[0]), int(pitch[1]))
    places = spec.get("places", {})
    if not isinstance(places, dict) or any(k not in ARTICULATIONS or not isinstance(v, (int, float)) or not 0 <= v <= 1
                                           for k, v in places.items()):
        raise UserError(f"{where}.places: expected articulation = fraction of the radius (0..1), got {places!r}")
    radius = 0.5 * _number(spec, "diameter", 0.0, where, positive=True)
    given = [k for k in _SWING_KEYS if k in spec]
    if given and kind != "plate":
        raise UserError(f"{where}.{given[0]}: only a plate (kind = \"plate\") swings on a stand, this is a {kind}")
    swing = {}
    if kind == "plate":
        swing = {"plate_mass": _number(spec, "mass", PLATE_AREAL_DENSITY * math.pi * radius**2, where, positive=True),
                 "swing_frequency": _number(spec, "swing_frequency", SWING_FREQUENCY, where, positive=True),
                 "swing_damping": _number(spec, "swing_damping", SWING_DAMPING, where)}
        if swing["swing_frequency"] > MAX_SWING_FREQUENCY:
            raise UserError(f"{where}.swing_frequency: expected at most {MAX_SWING_FREQUENCY:g} Hz, got "
                            f"{swing['swing_frequency']:g}")
    drum = Drum(
        name=name, center=center, normal=normal, radius=radius,
        rim_radius=_number(spec, "rim_radius", rim_r, where, positive=True),
        rim_height=_number(spec, "rim_height", rim_h, where),
        shell_depth=_number(spec, "shell_depth", depth, where),
        head_stiffness=_number(spec, "head_stiffness", hk, where, positive=True),
        head_damping=_number(spec, "head_damping", hc, where),
        rim_stiffness=_number(spec, "rim_stiffness", rk, where, positive=True),
        rim_damping=_number(spec, "rim_damping", rc, where),
        friction=_number(spec, "friction", mu, where),
        membrane=str(spec.get("sound", name)),
        two_sided=kind == "plate",
        **swing,
        params={"kit_piece": name, "kind": kind},
    )
    return Piece(name=name, kind=kind, drum=drum, sound=str(spec.get("sound", name)),
                 limbs=tuple(LIMBS.index(x) for x in limbs_spec), speeds=speeds,
                 reports_as=str(spec.get("reports_as", "")), pitch=pitch,
                 places={k: float(v) for k, v in places.items()})
