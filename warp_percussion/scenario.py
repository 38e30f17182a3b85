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
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from .errors import UserError

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib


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

    def check(self, value, where: str):
        if value is None and self.nullable:
            return None
        if self.list_of_numbers and isinstance(value, list):
            if not all(_is_number(x) for x in value):
                raise UserError(f"{where}: expected a number or a list of numbers, found {value!r}")
            return [self.check(float(x), where) for x in value]
        if float in self.kind and _is_number(value):
            value = float(value)
        elif not isinstance(value, self.kind) or (isinstance(value, bool) and bool not in self.kind):
            raise UserError(f"{where}: expected {self.describe()}, found {type(value).__name__} {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise UserError(f"{where}: expected a finite number, found {value!r}")
        for bound, ok, text in (
            (self.gt, lambda b: value > b, "> {}"),
            (self.ge, lambda b: value >= b, ">= {}"),
            (self.le, lambda b: value <= b, "<= {}"),
        ):
            if bound is not None and not ok(bound):
                raise UserError(f"{where}: expected a value {text.format(bound)}, found {value!r}")
        if self.choices is not None and value not in self.choices:
            hint = difflib.get_close_matches(str(value), [str(c) for c in self.choices], n=1)
            raise UserError(
                f"{where}: expected one of {list(self.choices)}, found {value!r}"
                + (f" (did you mean {hint[0]!r}?)" if hint else "")
            )
        return value

    def describe(self) -> str:
        names = {int: "an integer", float: "a number", str: "a string", bool: "true/false", dict: "a table"}
        text = " or ".join(names[k] for k in self.kind if k in names)
        return text + (" or a list of numbers" if self.list_of_numbers else "")

    def json_schema(self) -> dict:
        types = {int: "integer", float: "number", str: "string", bool: "boolean", dict: "object"}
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
        "preset": Field((str,), "adult", "Character preset.", choices=("adult",)),
        "stature": Field(NUMBER, 1.74, "Standing height [m].", gt=0),
        "body_mass": Field(NUMBER, 73.0, "Body mass [kg].", gt=0),
        "params": Field((dict,), {}, "Any other preset parameter (see ADULT_DEFAULTS), e.g. grip = \"french\"."),
    },
    "drum": {
        "preset": Field((str,), "snare", "Drum preset: snare (14-inch), tom (12-inch) or timpano (26-inch).",
                        choices=("snare", "tom", "timpano")),
        "center": Field(NUMBER, None, "Head centre [m], [x, y, z] (default: the preset's place).",
                        list_of_numbers=True, nullable=True),
        "tilt": Field(NUMBER, 0.0, "Tilt of the head toward the player [rad].", ge=-1.0, le=1.0),
        "params": Field((dict,), {}, "Any other drum field, e.g. head_stiffness = 8e4 (see warp_percussion.drum)."),
    },
    "reference": {
        "kind": Field((str,), "stroke", "Where the gesture comes from: the built-in stroke or a saved reference file.",
                      choices=("stroke", "file")),
        "rate": Field(NUMBER, 250.0, "Capture rate of a generated reference [Hz].", gt=0),
        "period": Field(NUMBER, 0.5, "Stroke period of the built-in stroke [s].", gt=0),
        "duration": Field(NUMBER, None, "Length of a generated reference [s] (default: sim.duration).", gt=0,
                          nullable=True),
        "file": Field((str,), None, "Saved reference (.npz), relative to the scenario file.", nullable=True),
    },
    "control": {
        "mode": Field((str,), "hybrid", "joint (track reference angles, ID) or hybrid (DLS IK to reference tips).",
                      choices=("joint", "hybrid")),
        "ks": Field(NUMBER, None, "Joint stiffness [N·m/rad]: one value or one per actuated DOF (default: preset).",
                    ge=0, list_of_numbers=True, nullable=True),
        "kd": Field(NUMBER, None, "Joint damping [N·m·s/rad]: one value or one per actuated DOF (default: preset).",
                    ge=0, list_of_numbers=True, nullable=True),
        "ik_gain": Field(NUMBER, 1.0, "DLS IK gain λ of eq. 1.", ge=0),
        "ik_damping": Field(NUMBER, 0.05, "DLS IK damping μ of eq. 1 [m].", ge=0),
        "ik_nullspace_gain": Field(NUMBER, 0.02, "Null-space pull per step toward the posture.", ge=0, le=1),
        "ik_nullspace_reference": Field(NUMBER, 1.0, "Null-space posture: 0 = rest, 1 = the reference angles.",
                                        ge=0, le=1),
        "gravity_compensation": Field(NUMBER, 0.0, "Gravity feed-forward weight (0 = the paper's pure springs).",
                                      ge=0, le=1),
    },
    "sim": {
        "dt": Field(NUMBER, 1.0e-3, "Simulation time step [s].", gt=0, le=0.01),
        "duration": Field(NUMBER, 2.0, "Simulated time [s].", gt=0),
        "record_rate": Field(NUMBER, 250.0, "Recording rate of trajectories [Hz].", gt=0),
        "device": Field((str,), "cpu", "Warp device: cpu or cuda:N."),
        "threads": Field((int,), None, "CPU threads (default: one per core).", ge=1, nullable=True),
    },
}


def _defaults(schema: dict) -> dict:
    return {k: (_defaults(v) if isinstance(v, dict) else copy.deepcopy(v.default)) for k, v in schema.items()}


def _validate(data: dict, schema: dict, source: str, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        path = prefix + key
        if key not in schema:
            hint = difflib.get_close_matches(key, list(schema), n=1)
            raise UserError(
                f"{source}: unknown key {path!r}" + (f" (did you mean {prefix + hint[0]!r}?)" if hint else "")
                + f"; expected one of: {', '.join(prefix + k for k in schema)}"
            )
        spec = schema[key]
        if isinstance(spec, dict):
            if not isinstance(value, dict):
                raise UserError(f"{source}: {path!r} must be a table, found {type(value).__name__} {value!r}")
            out[key] = _validate(value, spec, source, path + ".")
        else:
            out[key] = spec.check(value, f"{source}: {path!r}")
    return {**_defaults(schema), **out}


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


def _set_path(data: dict, key: str, value, source: str) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise UserError(f"{source}: override {key!r}: {part!r} is not a table")
    node[parts[-1]] = value


@dataclass
class Scenario:
    """A validated scenario: ``data`` has every key of :data:`SCHEMA`, defaults filled in."""

    data: dict
    source: str
    base_dir: Path = field(default_factory=Path.cwd)
    text: str = ""

    def __getitem__(self, key: str):
        node = self.data
        for part in key.split("."):
            node = node[part]
        return node

    @property
    def name(self) -> str:
        return self.data["name"] or Path(self.source).stem


def bundled_scenarios() -> dict[str, Path]:
    """Bundled scenario names → files."""
    root = resources.files("warp_percussion.scenarios")
    return {Path(p.name).stem: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def load_scenario(name_or_path, overrides: dict | list | None = None) -> Scenario:
    """Read, override and validate a scenario.

    Args:
        name_or_path: A bundled scenario's name (see ``warp-percussion list``) or a TOML file.
        overrides: ``{"sim.dt": 5e-4}`` or a list of ``"key.path=value"`` strings.
    """
    path = Path(str(name_or_path))
    bundled = bundled_scenarios()
    if not path.suffix and str(name_or_path) in bundled:
        path = bundled[str(name_or_path)]
    if not path.is_file():
        hint = difflib.get_close_matches(str(name_or_path), list(bundled), n=1)
        raise UserError(
            f"scenario {str(name_or_path)!r} is neither a bundled scenario nor a file"
            + (f" (did you mean {hint[0]!r}?)" if hint else "")
            + f"; bundled: {', '.join(sorted(bundled))}"
        )
    source = str(path)
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{source}: not valid TOML: {exc}") from None
    if isinstance(overrides, dict):
        overrides = [(k, v) for k, v in overrides.items()]
    else:
        overrides = [parse_override(o) if isinstance(o, str) else o for o in (overrides or [])]
    for key, value in overrides:
        _set_path(data, key, value, source)
    return Scenario(data=_validate(data, SCHEMA, source), source=source, base_dir=path.parent, text=text)
