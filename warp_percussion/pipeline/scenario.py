"""Scenario files (TOML): schema, validation, overrides and the bundled scenarios.

A scenario says everything a run needs. :func:`load_scenario` reads a bundled name or a path,
applies ``key.path=value`` overrides and validates every key against :data:`SCHEMA`: an error
names the file, the key path, what was expected and what was found, and unknown keys get a
"did you mean".
"""

from __future__ import annotations

import copy
import difflib
import math
import re
import warnings
from dataclasses import dataclass, field, is_dataclass, make_dataclass, replace
from dataclasses import fields as dataclass_fields
from functools import cached_property
from importlib import resources
from pathlib import Path

from ..bodies.character import GRIP_FOREARM_ROTATION, MAX_BODY_MASS, MAX_STATURE, PLAYER_IK_GAIN
from ..bodies.character import PRESETS as CHARACTER_PRESETS
from ..bodies.drum import PRESET_NAMES as DRUM_PRESETS
from ..bodies.reference import load_reference
from ..core.enums import CaptureFormat, Handedness, Location, Mode, ReferenceKind, UpAxis
from ..core.errors import UserError
from ..core.files import read_text
from ..core.units import LENGTH_UNITS
from ..gestures.performer import ARTICULATIONS, DYNAMICS
from ..mocap.cleaning import MocapWarning
from ..mocap.importer import read_capture

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

__all__ = [
    "CAPTURE_REHEARSALS",
    "DEFAULT_DURATION",
    "Field",
    "NUMBER",
    "SCHEMA",
    "Scenario",
    "ScenarioConfig",
    "bundled_files",
    "bundled_scenarios",
    "field_unit",
    "find_bundled_or_file",
    "json_schema",
    "key_position",
    "load_scenario",
    "lookup_field",
    "parse_override",
    "parse_toml",
    "scenario_from_settings",
]


@dataclass(frozen=True)
class Field:
    """One scalar key: its type(s), default, bounds and help text."""

    kind: tuple[type, ...]
    default: object
    doc: str
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    choices: tuple | None = None
    list_of_numbers: bool = False
    nullable: bool = False
    path: bool = False
    """A file name relative to the scenario file; it must exist."""

    def check(self, value, where):
        """``value`` checked (and a number made a float); ``where``: the key's name in error
        messages, or a function giving it (called only on an error)."""

        def fail(text: str):
            return UserError(f"{where() if callable(where) else where}: {text}")

        if value is None and self.nullable:
            return None
        if self.list_of_numbers and isinstance(value, list):
            if not all(_is_number(x) for x in value):
                raise fail(f"expected a number or a list of numbers, found {value!r}")
            return [self.check(float(x), where) for x in value]
        if float in self.kind and _is_number(value):
            value = float(value)
        elif not isinstance(value, self.kind) or (isinstance(value, bool) and bool not in self.kind):
            raise fail(f"expected {self.describe()}, found {type(value).__name__} {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise fail(f"expected a finite number, found {value!r}")
        if isinstance(value, int) and not isinstance(value, bool) and not -2**63 <= value < 2**63:
            raise fail(f"expected an integer that fits 64 bits, found {value!r}")
        for bound, ok, text in (
            (self.gt, lambda b: value > b, "> {}"),
            (self.ge, lambda b: value >= b, ">= {}"),
            (self.le, lambda b: value <= b, "<= {}"),
        ):
            if bound is not None and not ok(bound):
                raise fail(f"expected a value {text.format(bound)}, found {value!r}")
        if self.choices is not None and value not in self.choices:
            hint = difflib.get_close_matches(str(value), [str(c) for c in self.choices], n=1)
            raise fail(f"expected one of {list(self.choices)}, found {value!r}"
                       + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        return value

    def describe(self) -> str:
        names = {int: "an integer", float: "a number", str: "a string", bool: "true/false", dict: "a table", list: "a list"}
        text = " or ".join(names[k] for k in self.kind if k in names)
        return text + (" or a list of numbers" if self.list_of_numbers else "")

    def json_schema(self) -> dict:
        types = {int: "integer", float: "number", str: "string", bool: "boolean", dict: "object", list: "array"}
        schema: dict = {"description": self.doc}
        kinds = [types[k] for k in self.kind if k in types]
        if self.list_of_numbers:
            schema["anyOf"] = [{"type": kinds}, {"type": "array", "items": {"type": "number"}}]
        else:
            kinds += ["null"] if self.nullable else []
            schema["type"] = kinds if len(kinds) > 1 else kinds[0]
        if self.default is not None:
            schema["default"] = self.default
        for key, bound in (("exclusiveMinimum", self.gt), ("minimum", self.ge), ("maximum", self.le)):
            if bound is not None:
                schema[key] = bound
        if self.choices is not None:
            schema["enum"] = list(self.choices)
        return schema


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


NUMBER = (float,)
SCHEMA: dict = {
    "name": Field((str,), "", "Scenario name."),
    "description": Field((str,), "", "One line shown by `warp-percussion list`."),
    "variants": Field((int,), 1, "Number of variants run in parallel.", ge=1),
    "seed": Field((int,), 0, "Seed of every random choice (jitter, sampling).", ge=0),
    "character": {
        "preset": Field((str,), "adult", "Character preset: adult (right arm) or adult_two_hands (both arms).",
                        choices=tuple(p for p in CHARACTER_PRESETS if p != "drummer")),  # drummer: play's kits
        "stature": Field(NUMBER, 1.74, "Standing height [m].", gt=0, le=MAX_STATURE),
        "body_mass": Field(NUMBER, 73.0, "Body mass [kg].", gt=0, le=MAX_BODY_MASS),
        "params": Field((dict,), {}, "Any other preset parameter (see ADULT_DEFAULTS), e.g. grip = \"french\"."),
    },
    "drum": {
        "preset": Field((str,), "snare", "Drum preset: snare (14-inch), tom (12-inch) or timpano (26-inch).",
                        choices=tuple(DRUM_PRESETS)),
        "center": Field(NUMBER, None, "Head centre [m], [x, y, z] (default: the preset's place).",
                        list_of_numbers=True, nullable=True),
        "tilt": Field(NUMBER, 0.0, "Tilt of the head toward the player [rad].", ge=-1.0, le=1.0),
        "params": Field((dict,), {}, "Any other drum field, e.g. head_stiffness = 8e4 (see warp_percussion.bodies.drum)."),
        "fundamental": Field(NUMBER, None, "Frequency of the head's (0, 1) mode [Hz] (default: the membrane "
                             "preset's; the timpano's (1, 1) principal sounds at fundamental / 0.85).", gt=0,
                             nullable=True),
        "tension": Field(NUMBER, None, "Head tension [N/m] instead of fundamental: f01 = j01 / (2 pi R) "
                         "sqrt(T / sigma).", gt=0, nullable=True),
        "decay_time": Field(NUMBER, None, "Decay time of the (0, 1) mode [s] (default: the membrane preset's).",
                            gt=0, nullable=True),
        "modes": Field((int,), None, "Membrane modes for sound and coupling (default: the preset's; the timpano "
                       "has at most 6).", ge=1, le=200, nullable=True),
        "membrane_coupling": Field((bool,), False, "Two-way coupling: the head moves under the stick (its "
                                   "membrane displacement and velocity enter the contact)."),
    },
    "audio": {
        "sample_rate": Field((int,), 48000, "Audio rate of rendered sound [Hz].", ge=8000, le=384000),
        "tail": Field(NUMBER, 1.0, "Sound rendered after the end of the simulation [s] (the last strikes ring).",
                      ge=0),
        "listener_azimuth": Field(NUMBER, 0.0, "Azimuth of the listener around the drum axis [rad], from the "
                                  "head's u axis.", ge=-7.0, le=7.0),
        "clip_duration": Field(NUMBER, 0.5, "Length of each strike's audio clip in datasets [s].", gt=0, le=10),
    },
    "reference": {
        "kind": Field((str,), "stroke", "Where the gesture comes from: the built-in stroke, a saved reference file "
                      "(.npz, e.g. from import-mocap), a raw motion capture ([mocap] section) or the synthetic "
                      "performer ([performer] section).",
                      choices=ReferenceKind.values()),
        "rate": Field(NUMBER, 250.0, "Capture rate of a generated reference [Hz].", gt=0),
        "period": Field(NUMBER, 0.5, "Stroke period of the built-in stroke [s].", gt=0),
        "duration": Field(NUMBER, None, "Length of a generated reference [s] (default: sim.duration).", gt=0,
                          nullable=True),
        "file": Field((str,), None, "Saved reference (.npz), relative to the scenario file.", nullable=True,
                      path=True),
    },
    "mocap": {
        "file": Field((str,), None, "Capture file (C3D, CSV or BVH), relative to the scenario file.", nullable=True,
                      path=True),
        "format": Field((str,), None, "c3d, csv or bvh (default: from the file suffix).", nullable=True,
                        choices=CaptureFormat.values()),
        "units": Field((str,), None, "Length units of the file (C3D files say theirs).", nullable=True,
                       choices=tuple(LENGTH_UNITS)),
        "up_axis": Field((str,), None, "The file's up axis (default z; BVH y).", nullable=True, choices=UpAxis.values()),
        "handedness": Field((str,), "right", "The file's axes: right- or left-handed.", choices=Handedness.values()),
        "rate": Field(NUMBER, None, "Capture rate [Hz] where the file gives none.", gt=0, nullable=True),
        "tip": Field((str, list), None, "Tracked stick-tip marker / rigid body / BVH point: a name or one per hand.",
                     nullable=True),
        "butt": Field((str, list), None, "Stick-butt marker (or rigid body) per hand.", nullable=True),
        "shoulder_marker": Field((str, list), None, "Shoulder marker per hand (default: shoulder given or estimated).",
                                 nullable=True),
        "tip_offset": Field(NUMBER, 0.0, "Tracked point to tip centre [m]: a distance along the stick (markers) or "
                            "[x, y, z] (rigid-body frame; capture axes for markers).", list_of_numbers=True),
        "columns": Field((dict,), None, "CSV: track name -> its columns (default <name>_x, <name>_y, <name>_z).",
                         nullable=True),
        "time_column": Field((str,), None, "CSV: column of frame times [s].", nullable=True),
        "cutoff": Field(NUMBER, 12.0, "Impact-preserving low-pass cutoff [Hz] (null: no filtering).", gt=0,
                        nullable=True),
        "max_gap": Field((int,), 10, "Longest gap interpolated [frames].", ge=0),
        "head_normal": Field(NUMBER, None, "Captured head normal [x, y, z] (default: estimated).",
                             list_of_numbers=True, nullable=True),
        "head_center": Field(NUMBER, None, "Captured head centre [m] (default: the mean strike point).",
                             list_of_numbers=True, nullable=True),
        "shoulder": Field(NUMBER, None, "Captured shoulder [m], [x, y, z] (default: marker or butt-path fit).",
                          list_of_numbers=True, nullable=True),
        "scale": Field(NUMBER, None, "Size ratio simulated / captured (default: ratio of reach).", gt=0, nullable=True),
        "target": Field(NUMBER, [0.0, 0.0], "Head coordinates [m] where the played spot lands.", list_of_numbers=True),
        "options": Field((dict,), {}, "Any other import_mocap option (frames, rotation_order, degrees, butt_offset, "
                         "min_interval, min_speed, capture_tip_radius, ...)."),
    },
    "performer": {
        "stature": Field(NUMBER, None, "Performer's stature [m] (default: the character's; differ to test size "
                         "mismatch).", gt=0, le=MAX_STATURE, nullable=True),
        "body_mass": Field(NUMBER, None, "Performer's body mass [kg] (default: the character's).", gt=0,
                           le=MAX_BODY_MASS, nullable=True),
        "grip": Field((str,), None, "german, american or french (default: the character's grip).", nullable=True,
                      choices=tuple(GRIP_FOREARM_ROTATION)),
        "articulation": Field((str,), "legato", "Stroke shape.",
                              choices=tuple(ARTICULATIONS)),
        "dynamics": Field((str,), "mf", "Stroke height and striking speed.", choices=tuple(DYNAMICS)),
        "tempo": Field(NUMBER, 110.0, "Tempo [beats per minute].", gt=0),
        "subdivision": Field((int,), 2, "Notes per beat (1 quarters, 2 eighths, 4 sixteenths).", ge=1),
        "strokes": Field((int,), None, "Number of notes (default: as many as fit in the reference).", ge=1,
                         nullable=True),
        "lead_in": Field(NUMBER, 0.4, "Time before the first note [s].", ge=0),
        "location": Field((str,), "normal", "Impact location: center, normal (off centre toward the player), rim, "
                          "or point (x, y).", choices=Location.values()),
        "x": Field(NUMBER, None, "Head coordinate x [m] of location = \"point\" (or the rim's direction).",
                   nullable=True),
        "y": Field(NUMBER, None, "Head coordinate y [m] of location = \"point\" (or the rim's direction).",
                   nullable=True),
        "accents": Field((str,), None, "Accent pattern, repeated: x = accented, . = not (default: the "
                         "articulation's).", nullable=True),
        "jitter": Field(NUMBER, 0.0, "Timing jitter, standard deviation [s] (seeded by the scenario's seed).", ge=0),
        "scatter": Field(NUMBER, 0.0, "Impact point scatter in the head plane, standard deviation [m].", ge=0),
        "pattern": Field((str,), "R", "Sticking: R, L, RLRL, RRLL, ... or single, double, paradiddle, flam."),
        "seed_offset": Field((int,), 0, "Added to the scenario's seed for the performer's jitter and scatter.", ge=0),
    },
    "edit": {
        "impact_x": Field(NUMBER, None, "Move every strike to this head coordinate x [m] (with impact_y).",
                          nullable=True),
        "impact_y": Field(NUMBER, None, "Move every strike to this head coordinate y [m].", nullable=True),
        "offset_x": Field(NUMBER, 0.0, "Shift every strike along the head's x axis [m]."),
        "offset_y": Field(NUMBER, 0.0, "Shift every strike along the head's y axis [m]."),
        "height_scale": Field(NUMBER, 1.0, "Factor on the stroke height (and with it the striking speed).", gt=0,
                              le=4),
        "speed_scale": Field(NUMBER, 1.0, "Factor on the striking speed at each impact (heights kept).", ge=0.25,
                             le=3),
        "tempo_scale": Field(NUMBER, 1.0, "Factor on the tempo, keeping each stroke's phases (2 = twice as fast).",
                             ge=0.25, le=4),
        "retarget": Field((bool,), False, "Re-solve the reference's joint angles for the simulated character (so "
                          "the joint mode plays the tip path at its size)."),
    },
    "control": {
        "mode": Field((str,), "hybrid", "joint (track reference angles, ID) or hybrid (DLS IK to reference tips).",
                      choices=Mode.values()),
        "ks": Field(NUMBER, None, "Joint stiffness [N·m/rad]: one value or one per actuated DOF (default: preset).",
                    ge=0, list_of_numbers=True, nullable=True),
        "kd": Field(NUMBER, None, "Joint damping [N·m·s/rad]: one value or one per actuated DOF (default: preset).",
                    ge=0, list_of_numbers=True, nullable=True),
        "player": Field((str,), "auto", "Whose arm: the character preset's springs with λ = 1 (preset); a trained "
                        "player's, springs ×4 / ×2 and λ = 4 (trained); the trained stiffness with λ = 8 and "
                        "damping ×2√2 (capture, the hybrid loop's damping ratio kept at the higher gain); joint "
                        "mode gets the same springs. auto: capture for file and mocap references, else preset. "
                        "ks, kd, ik_gain given win.", choices=("auto", "preset", "trained", "capture")),
        "ik_gain": Field(NUMBER, None, "DLS IK gain λ of eq. 1 (default: the player's, 1 or 4).", ge=0, nullable=True),
        "rehearsals": Field((int,), None, "Hybrid mode: plays of the take before the one kept, each learning the "
                            "approach feed-forward and line speeds that make the strikes meet the head at the "
                            "intended normal speed (0 = off; default: 3 for file and mocap references, else 0; "
                            "joint mode is never rehearsed).", ge=0, le=10, nullable=True),
        "ik_damping": Field(NUMBER, 0.05, "DLS IK damping μ of eq. 1 [m].", ge=0),
        "ik_nullspace_gain": Field(NUMBER, 0.02, "Null-space pull per step toward the posture.", ge=0, le=1),
        "ik_nullspace_reference": Field(NUMBER, 1.0, "Null-space posture: 0 = rest, 1 = the reference angles.",
                                        ge=0, le=1),
        "gravity_compensation": Field(NUMBER, 0.0, "Gravity feed-forward weight (0 = the paper's pure springs).",
                                      ge=0, le=1),
    },
    "sim": {
        "dt": Field(NUMBER, 1.0e-3, "Simulation time step [s] (1 µs to 10 ms).", ge=1.0e-6, le=0.01),
        "duration": Field(NUMBER, None, "Simulated time [s] (default: the reference's length for file and mocap "
                          "references, else reference.duration or 2 s; more than a reference holds is refused).",
                          gt=0, nullable=True),
        "record_rate": Field(NUMBER, 250.0, "Recording rate of trajectories [Hz] (at least 10 frames a second; at "
                             "most one frame a step).", ge=10),
        "device": Field((str,), "cpu", "Warp device: cpu or cuda:N."),
        "threads": Field((int,), None, "CPU threads (default: one per core).", ge=1, nullable=True),
        "contact_substeps": Field((int,), 10, "Sub-steps of a step in or near contact (force windows sample at "
                                  "contact_substeps / dt).", ge=1, le=1000),
        "merge_gap": Field(NUMBER, 0.025, "Re-contacts within this time [s] of the last contact are one strike "
                           "(chatter).", ge=0, le=1),
        "force_window": Field(NUMBER, 0.02, "Length of each strike's recorded force window [s].", gt=0, le=1),
        "strike_capacity": Field((int,), None, "Strike events kept per variant (default: from the reference's "
                                 "intended strikes); more are counted as overflow.", ge=1, le=1_000_000,
                                 nullable=True),
    },
    "outputs": {
        "trajectories": Field((bool,), True, "Write trajectories (a sweep: trajectories/part-NNNNN.npz per shard)."),
        "trajectory_rate": Field(NUMBER, None, "Rate of written trajectories [Hz] (default: sim.record_rate); "
                                 "frames are picked from the recording, never interpolated.", gt=0, nullable=True),
        "force_windows": Field((bool,), True, "Write each strike's contact-force window (forces/part-NNNNN.npy)."),
        "strikes": Field((bool,), True, "Write the strike table (strikes/part-NNNNN.parquet)."),
        "audio": Field((bool,), False, "`run --out`: also write the sound of every variant (audio/*.wav, "
                       "audio/audio.json with the batch gain); see [audio]."),
        "strike_audio": Field((bool,), False, "A sweep: write an audio clip per strike row (audio/part-NNNNN.npy, "
                              "float32, unnormalised; see audio.clip_duration)."),
        "usd": Field((str,), None, "`run --out`: also write the run as a USD stage, this file in the run folder "
                     "(.usda text, .usdc / .usd binary), every variant on a grid at the recording rate.",
                     nullable=True),
        "render": Field((str,), None, "`run --out`: also render the run with pyvista, this file in the run folder "
                        "(.png: the first strike of variant 0; .mp4 / .gif: an animation at 30 fps).",
                        nullable=True),
    },
}


def _field_type(spec: Field):
    kinds = {int: "int", float: "float", str: "str", bool: "bool", dict: "dict", list: "list"}
    text = " | ".join(kinds[k] for k in spec.kind) + (" | list[float]" if spec.list_of_numbers else "")
    return text + (" | None" if spec.nullable else "")


def _section_class(name: str, schema: dict) -> type:
    """A frozen dataclass for one schema table, its fields (and nested tables) named and documented
    as the schema has them, so code reads ``scenario.sim.dt`` instead of spelling keys."""
    fields_ = []
    for key, spec in schema.items():
        if isinstance(spec, dict):
            fields_.append((key, _section_class(key if name == "scenario" else f"{name}_{key}", spec)))
        else:
            fields_.append((key, _field_type(spec)))
    title = "".join(part.capitalize() for part in name.split("_")) + "Config"
    cls = make_dataclass(title, fields_, frozen=True)
    cls.__module__ = __name__
    globals()[title] = cls  # importable by name, so scenarios pickle (Ray workers)
    cls.__doc__ = f"The validated ``[{name}]`` table of a scenario: " + "; ".join(
        f"``{k}``: {v.doc}" for k, v in schema.items() if isinstance(v, Field))
    return cls


def _typed(cls: type, data: dict):
    """``data`` (validated, defaults filled in) as an instance of ``cls`` (see :func:`_section_class`)."""
    values = {}
    for f in dataclass_fields(cls):
        value = data[f.name]
        values[f.name] = _typed(f.type, value) if isinstance(f.type, type) and is_dataclass(f.type) else value
    return cls(**values)


ScenarioConfig = _section_class("scenario", SCHEMA)
"""Every scenario key as a typed, frozen attribute: ``config.sim.dt``, ``config.performer.tempo``."""


def _defaults(schema: dict) -> dict:
    return {k: (_defaults(v) if isinstance(v, dict) else copy.deepcopy(v.default)) for k, v in schema.items()}


def _validate(data: dict, schema: dict, where, prefix: str = "") -> dict:
    """Check ``data`` against ``schema``; ``where(path)`` names a key path in error messages."""
    out = {}
    for key, value in data.items():
        path = prefix + key
        if key not in schema:
            hint = difflib.get_close_matches(key, list(schema), n=1)
            raise UserError(
                f"{where(path)}: unknown key" + (f" (did you mean {prefix + hint[0]!r}?)" if hint else "")
                + f"; expected one of: {', '.join(prefix + k for k in schema)}"
            )
        spec = schema[key]
        if isinstance(spec, dict):
            if not isinstance(value, dict):
                raise UserError(f"{where(path)}: expected a table, found {type(value).__name__} {value!r}")
            out[key] = _validate(value, spec, where, path + ".")
        else:
            out[key] = spec.check(value, lambda path=path: where(path))  # the key is found in the text only on an error
    return {**_defaults(schema), **out}


def _check_files(data: dict, schema: dict, base_dir: Path, where, prefix: str = "") -> None:
    """Every ``Field(path=True)`` value names an existing file (relative to ``base_dir``)."""
    for key, spec in schema.items():
        value = data.get(key)
        if isinstance(spec, dict):
            _check_files(value or {}, spec, base_dir, where, prefix + key + ".")
        elif spec.path and value is not None and not (base_dir / value).is_file():
            raise UserError(f"{where(prefix + key)}: expected an existing file, found {value!r} "
                            f"(no such file: {base_dir / value})")


def key_position(text: str, path: str) -> tuple[int, int] | None:
    """(line, column), 1-based, where ``path`` (``"sim.dt"``) is set in TOML ``text``, or where its
    nearest enclosing table is (an inline table, say); None if the text never names it."""
    table, best, best_depth = "", None, 0
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        header = re.fullmatch(r"\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?", stripped)
        if header:
            table = header.group(1).replace('"', "").replace(" ", "")
            name, column = table, line.index("[") + 1
        else:
            match = re.match(r"\s*([A-Za-z0-9_\-.\"' ]+?)\s*=", line)
            if not match:
                continue
            key = match.group(1).replace('"', "").replace("'", "").replace(" ", "")
            name, column = (f"{table}.{key}" if table else key), match.start(1) + 1
        if name == path:
            return number, column
        if path.startswith(name + ".") and name.count(".") + 1 > best_depth:
            best, best_depth = (number, column), name.count(".") + 1
    return best


def _namer(source: str, text: str, overridden: set[str] = frozenset()):
    """``where(path)`` for error messages: ``file:line:col: 'key.path'``, or ``override 'key.path'`` for
    a key set by an override (``-o``): not the file's, whose path (the installed copy of a bundled
    scenario, say) would point the user at the wrong place."""

    def where(path: str) -> str:
        if path in overridden:
            return f"override {path!r}"
        position = key_position(text, path) if text else None
        return f"{source}:{position[0]}:{position[1]}: {path!r}" if position else f"{source}: {path!r}"

    return where


def lookup_field(path: str) -> tuple[Field | None, str]:
    """The :class:`Field` that ``path`` names and the rest of the path inside it (a ``params``
    table's own keys, say ``"grip"`` of ``"character.params.grip"``); ``(None, "")`` if the schema
    has no such key."""
    node, parts = SCHEMA, path.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            return None, ""
        node = node[part]
        if isinstance(node, Field):
            return node, ".".join(parts[i + 1:])
    return None, ""


def field_unit(path: str) -> str | None:
    """The unit of a scenario key, as its documentation gives it (``"sim.dt"`` -> ``"s"``), or None."""
    spec, rest = lookup_field(path)
    match = re.search(r"\[([^\],]+)\]", spec.doc) if spec is not None and not rest else None
    return match.group(1) if match else None


def json_schema() -> dict:
    """The scenario format as a JSON Schema (draft 2020-12), for editors."""

    def section(schema: dict) -> dict:
        return {
            "type": "object",
            "additionalProperties": False,
            "properties": {k: section(v) if isinstance(v, dict) else v.json_schema() for k, v in schema.items()},
        }

    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "warp-percussion scenario",
            **section(SCHEMA)}


def parse_override(text: str) -> tuple[str, object]:
    """``"key.path=value"`` → ``("key.path", value)``, the value parsed as TOML (bare words stay strings)."""
    if "=" not in text:
        raise UserError(f"override {text!r}: expected key.path=value")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _set_path(data: dict, key: str, value) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise UserError(f"override {key!r}: {part!r} is a value, not a table")
    node[parts[-1]] = value


@dataclass
class Scenario:
    """A validated scenario: ``data`` has every key of :data:`SCHEMA`, defaults filled in.

    Read it typed, as attributes (``scenario.sim.dt``, ``scenario.character.preset``: see
    :data:`ScenarioConfig`), or by key path (``scenario["sim.dt"]``) where the key is data, as in
    sweeps and overrides.
    """

    data: dict
    source: str
    base_dir: Path = field(default_factory=Path.cwd)
    text: str = ""

    def __getitem__(self, key: str):
        node = self.data
        for part in key.split("."):
            node = node[part]
        return node

    @cached_property
    def config(self) -> ScenarioConfig:
        """The whole scenario as typed, frozen sections."""
        return _typed(ScenarioConfig, self.data)

    def __getattr__(self, name: str):
        if name in SCHEMA:  # scenario.sim, scenario.variants, ...
            return getattr(self.config, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def with_overrides(self, overrides: dict) -> Scenario:
        """A copy with ``{"key.path": value}`` applied and validated again (the file is not re-read)."""
        return _overridden(copy.deepcopy(self.data), list(overrides.items()), self.source, self.text, self.base_dir)

    def with_checked_values(self, values: dict) -> Scenario:
        """A copy with ``{"key.path": value}`` set as given, not validated again: for values already
        checked against their :class:`Field` (a sweep checks its axes once). The sections a value
        does not touch are shared with this scenario (treat a scenario's data as read-only)."""
        data = dict(self.data)
        for key, value in values.items():
            *tables, last = key.split(".")
            node = data
            for part in tables:
                node[part] = dict(node[part])
                node = node[part]
            node[last] = value
        return replace(self, data=data)

    @property
    def name(self) -> str:
        return self.data["name"] or Path(self.source).stem


def _overridden(data: dict, overrides: list[tuple[str, object]], source: str, text: str, base_dir: Path) -> Scenario:
    """The scenario of parsed ``data`` (changed in place) with ``overrides`` applied, validated and
    its files checked; errors name ``source`` (with ``text``'s line numbers) or the override."""
    for key, value in overrides:
        _set_path(data, key, value)
    where = _namer(source, text, {key for key, _ in overrides})
    data = _validate(data, SCHEMA, where)
    _check_files(data, SCHEMA, base_dir, where)
    if data["sim"]["duration"] is None:
        data["sim"]["duration"] = _reference_length(data, base_dir, where)
    control = data["control"]
    if control["player"] == "auto":
        control["player"] = "capture" if data["reference"]["kind"] in ("file", "mocap") else "preset"
    if control["ik_gain"] is None:
        control["ik_gain"] = PLAYER_IK_GAIN[control["player"]]
    if control["rehearsals"] is None:
        control["rehearsals"] = CAPTURE_REHEARSALS if data["reference"]["kind"] in ("file", "mocap") else 0
    return Scenario(data=data, source=source, base_dir=base_dir, text=text)


#: Rehearsals of a captured take by default (``control.rehearsals``): the first takes most of the
#: ring out of the approach, the next two set the line speeds (pipeline/rehearsal.py).
CAPTURE_REHEARSALS = 3
#: Simulated time [s] of a scenario whose reference has no length of its own.
DEFAULT_DURATION = 2.0


def _reference_length(data: dict, base_dir: Path, where) -> float:
    """The run's length when ``sim.duration`` is left out: the whole reference file or capture [s]
    (the capture only read, not imported), else ``reference.duration`` or :data:`DEFAULT_DURATION`."""
    r, m = data["reference"], data["mocap"]
    if r["kind"] == "file" and r["file"]:
        return load_reference(base_dir / r["file"]).duration
    if r["kind"] == "mocap" and m["file"] and m["tip"]:
        reading = {k: m[k] for k in ("format", "units", "up_axis", "handedness", "rate", "columns", "time_column",
                                     "max_gap")}
        reading.update({k: v for k, v in m["options"].items() if k in ("frames", "rotation_order", "degrees")})
        names = [n for key in ("tip", "butt", "shoulder_marker") for n in ([m[key]] if isinstance(m[key], str) else m[key] or [])]
        with warnings.catch_warnings():  # the import that follows reports the capture's gaps
            warnings.simplefilter("ignore", MocapWarning)
            capture = read_capture(base_dir / m["file"], names=names, **reading)
        return (capture.frame_count - 1) / capture.rate
    return r["duration"] or DEFAULT_DURATION


def bundled_files(folder: str = "") -> dict[str, Path]:
    """Bundled names → TOML files of the package's ``scenarios/`` (or its sub-``folder``)."""
    root = resources.files("warp_percussion.scenarios")
    root = root / folder if folder else root
    return {Path(p.name).stem: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def bundled_scenarios() -> dict[str, Path]:
    """Bundled scenario names → files."""
    return bundled_files()


def find_bundled_or_file(name_or_path, bundled: dict[str, Path], what: str) -> Path:
    """The file of a bundled ``what`` (a name without suffix) or the path itself, which must exist."""
    path = Path(str(name_or_path))
    if not path.suffix and str(name_or_path) in bundled:
        path = bundled[str(name_or_path)]
    if not path.is_file():
        hint = difflib.get_close_matches(str(name_or_path), list(bundled), n=1)
        raise UserError(
            f"{what} {str(name_or_path)!r} is neither a bundled {what} nor a file"
            + (f" (did you mean {hint[0]!r}?)" if hint else "")
            + f"; bundled: {', '.join(sorted(bundled))}"
        )
    return path


def load_scenario(name_or_path, *, overrides: dict | list | None = None) -> Scenario:
    """Read, override and validate a scenario.

    Args:
        name_or_path: A bundled scenario's name (see ``warp-percussion list``) or a TOML file.
        overrides: ``{"sim.dt": 5e-4}`` or a list of ``"key.path=value"`` strings.
    """
    path = find_bundled_or_file(name_or_path, bundled_scenarios(), "scenario")
    source, text = str(path), read_text(path, what="scenario file (TOML)")
    if isinstance(overrides, dict):
        overrides = list(overrides.items())
    else:
        overrides = [_from_here(parse_override(o)) if isinstance(o, str) else o for o in (overrides or [])]
    return _overridden(parse_toml(text, source), overrides, source, text, path.parent)


def _from_here(override: tuple[str, object]) -> tuple[str, object]:
    """A ``"key.path=value"`` override of a file key (``reference.file``, ``mocap.file``) names the file
    from the current folder, where it was typed, not from the scenario file's (a bundled one's is
    the installed package)."""
    key, value = override
    spec, rest = lookup_field(key)
    if spec is not None and spec.path and not rest and isinstance(value, str) and value:
        value = str(Path(value).absolute())
    return key, value


def parse_toml(text: str, source: str) -> dict:
    """Parse TOML ``text``; a syntax error becomes a :class:`UserError` ``file:line:col: ...``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message, lines = str(exc), text.splitlines()
        at = re.search(r"\(at line (\d+), column (\d+)\)", message)
        end = re.search(r"\(at end of document\)", message)
        if at or end:
            row, column = (int(at.group(1)), int(at.group(2))) if at else (len(lines), len(lines[-1]) + 1 if lines else 1)
            line = lines[row - 1].strip() if 0 < row <= len(lines) else ""
            raise UserError(f"{source}:{row}:{column}: not valid TOML: {message[: (at or end).start()].strip()}"
                            + (f" in {line!r}" if line else "")) from None
        raise UserError(f"{source}: not valid TOML: {message}") from None


def scenario_from_settings(data: dict, source: str, *, base_dir=None) -> Scenario:
    """A scenario from already parsed settings (e.g. the ``settings`` of a run's summary.json),
    validated like a file; ``source`` names where they came from in error messages."""
    return Scenario(data=_validate(data, SCHEMA, _namer(source, "")), source=source,
                    base_dir=Path(base_dir or Path.cwd()))
