"""Parameter sweeps: a base scenario plus axes over scalar scenario keys, expanded lazily.

A sweep file (TOML)::

    [sweep]
    scenario = "basic-stroke"      # a bundled name, or a path relative to this file
    method = "random"              # grid | zip | random | latin
    samples = 1000                 # random and latin: how many variants
    seed = 7                       # every random choice of the sweep derives from it

    [set]                          # fixed overrides, applied to every variant
    "sim.duration" = 0.5

    [axes]                         # key path = values, a range or choices
    "control.ks" = [10.0, 20.0, 40.0]                      # values (grid, zip; random/latin: choices)
    "control.ik_gain" = { low = 0.5, high = 1.5 }          # uniform range (random, latin)
    "character.stature" = { low = 1.5, high = 1.9, log = true }   # log-uniform range
    "character.params.grip" = { choices = ["german", "french"] }
    "drum.params.head_stiffness" = { low = 5e4, high = 2e5, count = 4, log = true }  # grid of 4

``grid`` takes the product of the axes (the last axis varies fastest), ``zip`` walks lists of one
length side by side, ``random`` draws each axis independently and ``latin`` draws a Latin
hypercube (each axis cut into ``samples`` strata, each stratum used once). :func:`expand` yields
``(variant_index, overrides)`` one variant at a time; a variant's values and its scenario ``seed``
depend only on the sweep seed and its index, so any batching gives the same variants.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from ..core.enums import SweepMethod
from ..core.errors import UserError
from ..core.files import read_text
from .build import scenario_character, scenario_drum, scenario_membrane
from .scenario import (
    Scenario,
    bundled_files,
    bundled_scenarios,
    find_bundled_or_file,
    load_scenario,
    lookup_field,
    parse_toml,
)

__all__ = [
    "Axis",
    "NOT_SWEPT",
    "SECTIONS",
    "SPEC_KEYS",
    "SWEEP_KEYS",
    "Sweep",
    "bundled_sweeps",
    "expand",
    "load_sweep",
    "sweep_description",
    "variant_seed",
]

SPEC_KEYS = ("values", "choices", "low", "high", "log", "count")
SWEEP_KEYS = ("scenario", "method", "samples", "seed", "batch_size", "description")
SECTIONS = ("sweep", "set", "axes")
NOT_SWEPT = ("name", "description", "variants", "seed", "sim.device", "sim.threads")
"""Scenario keys that are not parameters of a variant (``seed`` derives from the sweep seed)."""


@dataclass(frozen=True)
class Axis:
    """One swept key.

    Attributes:
        path: Scenario key path, e.g. ``"control.ks"``.
        values: Discrete values (``values``, ``choices`` or a gridded range), or None for a
            continuous range.
        low: Lower end of a continuous range.
        high: Upper end of a continuous range.
        log: Whether the range is sampled (or gridded) uniformly in log space.
    """

    path: str
    values: tuple | None = None
    low: float | None = None
    high: float | None = None
    log: bool = False

    def at(self, unit: float):
        """The axis value at ``unit`` ∈ [0, 1): a point of the range, or a choice."""
        if self.values is not None:
            return self.values[min(int(unit * len(self.values)), len(self.values) - 1)]
        if self.log:
            return float(math.exp(math.log(self.low) + unit * (math.log(self.high) - math.log(self.low))))
        return float(self.low + unit * (self.high - self.low))


@dataclass
class Sweep:
    """A validated sweep.

    Attributes:
        source: The sweep file.
        text: Its text (kept for the dataset manifest).
        base: The base scenario with ``[set]`` applied.
        method: One of :class:`~warp_percussion.core.enums.SweepMethod`.
        axes: The swept keys, in file order.
        seed: Sweep seed.
        variant_count: Number of variants.
        batch_size: Variants per shard from the file, or None (sized to the device).
        fixed: The ``[set]`` overrides.
    """

    source: str
    text: str
    base: Scenario
    method: str
    axes: list[Axis]
    seed: int
    variant_count: int
    batch_size: int | None = None
    fixed: dict = field(default_factory=dict)

    @property
    def parameter_names(self) -> list[str]:
        """Columns that the dataset tables carry for each variant: the axis paths, then ``seed``."""
        return [a.path for a in self.axes] + ["seed"]

    def with_seed(self, seed: int) -> Sweep:
        """The same sweep with another seed (``--seed`` on the command line)."""
        return replace(self, seed=seed)

    @cached_property
    def _strata(self) -> np.ndarray:
        """Latin hypercube: stratum of each variant on each axis, int32 (axis_count, variant_count);
        one seeded permutation per axis."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(2**32 - 1,)))
        return np.stack([rng.permutation(self.variant_count).astype(np.int32) for _ in self.axes])

    def variant(self, index: int) -> dict:
        """Overrides of variant ``index``: ``{axis path: value, ..., "seed": derived seed}``."""
        if not 0 <= index < self.variant_count:
            raise IndexError(f"variant {index} outside 0..{self.variant_count - 1}")
        if self.method == "grid":
            values, rest = {}, index
            for axis in reversed(self.axes):
                rest, k = divmod(rest, len(axis.values))
                values[axis.path] = axis.values[k]
            values = {a.path: values[a.path] for a in self.axes}
        elif self.method == "zip":
            values = {a.path: a.values[index] for a in self.axes}
        else:
            units = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(index, 1))).random(
                len(self.axes))
            if self.method == "latin":
                units = (self._strata[:, index] + units) / self.variant_count
            values = {a.path: a.at(float(u)) for a, u in zip(self.axes, units)}
        values["seed"] = variant_seed(self.seed, index)
        return values

    def scenario(self, index: int) -> Scenario:
        """The validated scenario of variant ``index``."""
        return self.scenarios(index, index + 1)[0]

    def scenarios(self, start: int, stop: int, *, variants: list[dict] | None = None) -> list[Scenario]:
        """The validated scenarios of variants ``start`` to ``stop`` (``variants``: their overrides, if
        already drawn). The base was validated once; each axis's values are checked here together by
        the axis's own rule, so a variant is not validated again as a whole."""
        variants = variants if variants is not None else [self.variant(i) for i in range(start, stop)]
        for axis in self.axes:
            _check_axis_values(self, axis, [v[axis.path] for v in variants], start)
        return [self.base.with_checked_values(v) for v in variants]


def _check_axis_values(sweep: Sweep, axis: Axis, values: list, start: int) -> None:
    """Check the values one axis takes in variants ``start``, ``start + 1``, ... by its field's rule:
    each distinct value of a discrete axis, the extremes of a range (the rules are bounds, so the
    values between pass too); an error names the sweep file, the axis and the first bad variant."""
    field_, rest = lookup_field(axis.path)
    if rest:  # a preset's own parameter: checked by building the preset (_check_params)
        return
    if axis.values is None:
        numbers = np.asarray(values, dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(numbers))
        candidates = [int(bad[0])] if bad.size else [int(numbers.argmin()), int(numbers.argmax())]
    else:
        candidates = list({repr(v): k for k, v in reversed(list(enumerate(values)))}.values())
    for k in sorted(candidates):
        where = f"{sweep.source}: 'axes.{axis.path}': variant {start + k}"
        field_.check(values[k], where)
        if field_.path and not (sweep.base.base_dir / values[k]).is_file():
            raise UserError(f"{where}: expected an existing file, found {values[k]!r}")


def variant_seed(sweep_seed: int, index: int) -> int:
    """Scenario seed of variant ``index``: a function of the sweep seed and the index only."""
    return int(np.random.SeedSequence(sweep_seed, spawn_key=(index, 0)).generate_state(1)[0] & 0x7FFFFFFF)


def expand(sweep: Sweep, start: int = 0, stop: int | None = None) -> Iterator[tuple[int, dict]]:
    """``(variant_index, overrides)`` for variants ``start`` to ``stop`` (default: all), one at a time."""
    stop = sweep.variant_count if stop is None else min(stop, sweep.variant_count)
    for index in range(start, stop):
        yield index, sweep.variant(index)


def bundled_sweeps() -> dict[str, Path]:
    """Bundled sweep names → files (``scenarios/sweeps/*.toml``)."""
    return bundled_files("sweeps")


def sweep_description(path) -> str:
    """The ``sweep.description`` line of a sweep file (for ``warp-percussion list``)."""
    return str(parse_toml(read_text(path, what="sweep file (TOML)"), str(path)).get("sweep", {}).get("description", ""))


def load_sweep(name_or_path, *, seed: int | None = None) -> Sweep:
    """Read and validate a sweep: a bundled name (see ``warp-percussion list``) or a TOML file
    (see the module docstring); ``seed`` replaces the file's ``sweep.seed``."""
    path = find_bundled_or_file(name_or_path, bundled_sweeps(), "sweep")
    source, text = str(path), read_text(path, what="sweep file (TOML)")
    data = parse_toml(text, source)
    for key in data:
        if key not in SECTIONS:
            hint = difflib.get_close_matches(key, SECTIONS, n=1)
            raise UserError(f"{source}: unknown section {key!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                            + f"; expected: {', '.join(SECTIONS)}")
        if not isinstance(data[key], dict):
            raise UserError(f"{source}: {key!r}: expected a table, found {type(data[key]).__name__}")
    head = data.get("sweep", {})
    for key in head:
        if key not in SWEEP_KEYS:
            hint = difflib.get_close_matches(key, SWEEP_KEYS, n=1)
            raise UserError(f"{source}: unknown key 'sweep.{key}'" + (f" (did you mean 'sweep.{hint[0]}'?)" if hint
                            else "") + f"; expected one of: {', '.join('sweep.' + k for k in SWEEP_KEYS)}")
    method = _get(head, "method", str, "grid", source)
    if method not in SweepMethod.values():
        raise UserError(f"{source}: 'sweep.method': expected one of {list(SweepMethod.values())}, found {method!r}")
    if "scenario" not in head:
        raise UserError(f"{source}: 'sweep.scenario': expected a bundled scenario name or a path, found nothing")
    base_name = _get(head, "scenario", str, None, source)
    base_path = path.parent / base_name
    fixed = _flatten(data.get("set", {}))
    try:
        base = load_scenario(base_path if base_path.is_file() or base_name not in bundled_scenarios() else base_name,
                             overrides=fixed)
    except UserError as exc:
        raise UserError(f"{source}: 'sweep.scenario' = {base_name!r}: {exc}") from None
    axes = [_axis(p, spec, method, source) for p, spec in _flatten(data.get("axes", {}), spec_leaves=True).items()]
    if not axes:
        raise UserError(f"{source}: 'axes': expected at least one swept key, found none")
    sweep_seed = _get(head, "seed", int, 0, source) if seed is None else seed
    if sweep_seed < 0:
        raise UserError(f"{source}: 'sweep.seed': expected an integer >= 0, found {sweep_seed}")
    if method == "grid":
        count = math.prod(len(a.values) for a in axes)
    elif method == "zip":
        lengths = {a.path: len(a.values) for a in axes}
        if len(set(lengths.values())) > 1:
            raise UserError(f"{source}: 'axes': method \"zip\" needs lists of one length, found {lengths}")
        count = next(iter(lengths.values()))
    else:
        if "samples" not in head:
            raise UserError(f"{source}: 'sweep.samples': method {method!r} needs the number of variants, found nothing")
        count = _get(head, "samples", int, None, source)
    if method in ("grid", "zip") and "samples" in head:
        raise UserError(f"{source}: 'sweep.samples': method {method!r} counts its variants from the axes; remove it")
    if count < 1:
        raise UserError(f"{source}: 'sweep.samples': expected an integer >= 1, found {count}")
    batch_size = _get(head, "batch_size", int, None, source)
    if batch_size is not None and batch_size < 1:
        raise UserError(f"{source}: 'sweep.batch_size': expected an integer >= 1, found {batch_size}")
    sweep = Sweep(source, text, base, method, axes, sweep_seed, count, batch_size, fixed)
    _check_params(sweep)
    return sweep


def _get(table: dict, key: str, kind: type, default, source: str):
    value = table.get(key, default)
    if value is not None and (not isinstance(value, kind) or isinstance(value, bool) and kind is not bool):
        names = {int: "an integer", str: "a string", float: "a number"}
        raise UserError(f"{source}: 'sweep.{key}': expected {names[kind]}, found {type(value).__name__} {value!r}")
    return value


def _flatten(table: dict, prefix: str = "", spec_leaves: bool = False) -> dict:
    """``{"control": {"ks": v}}`` → ``{"control.ks": v}``; with ``spec_leaves``, a table whose keys
    are all axis-spec keys (``low``, ``values``, ...) is a leaf."""
    out = {}
    for key, value in table.items():
        path = prefix + key
        if isinstance(value, dict) and not (spec_leaves and value and set(value) <= set(SPEC_KEYS)):
            out.update(_flatten(value, path + ".", spec_leaves))
        else:
            out[path] = value
    return out


def _axis(path: str, spec, method: str, source: str) -> Axis:
    """Validate one axis against the scenario schema (the same :class:`Field` checks as a scenario)."""
    where = f"{source}: 'axes.{path}'"
    field_, rest = lookup_field(path)
    if field_ is None:
        raise UserError(f"{where}: not a scenario key (see `warp-percussion schema`)")
    if field_.kind == (dict,) and not rest:
        raise UserError(f"{where}: is a table; sweep one of its keys, e.g. '{path}.<name>'")
    if rest and field_.kind != (dict,):
        raise UserError(f"{where}: {path.rsplit('.', 1)[0]!r} is not a table")
    if path.startswith("outputs.") or path in NOT_SWEPT:
        raise UserError(f"{where}: not a simulation parameter; set it in [set] instead")

    def check(value):
        if isinstance(value, (list, dict)):
            raise UserError(f"{where}: expected scalar values (a number, string or true/false), found {value!r}")
        return field_.check(value, where) if not rest else value

    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise UserError(f"{where}: expected a list of values or a table such as {{ low = 0.5, high = 2.0 }}, "
                        f"found {type(spec).__name__} {spec!r}")
    unknown = set(spec) - set(SPEC_KEYS)
    if unknown:
        raise UserError(f"{where}: unknown key(s) {sorted(unknown)}; expected some of {list(SPEC_KEYS)}")
    if "values" in spec or "choices" in spec:
        if "values" in spec and "choices" in spec or set(spec) - {"values", "choices"}:
            raise UserError(f"{where}: give either values or choices, nothing else")
        values = spec.get("values", spec.get("choices"))
        if not isinstance(values, list) or not values:
            raise UserError(f"{where}: expected a non-empty list of values, found {values!r}")
        return Axis(path, values=_one_type(tuple(check(v) for v in values), where))
    if "low" not in spec or "high" not in spec:
        raise UserError(f"{where}: a range needs both low and high, found {spec!r}")
    low, high, log = check(spec["low"]), check(spec["high"]), spec.get("log", False)
    for key, value in (("low", low), ("high", high)):
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise UserError(f"{where}.{key}: expected a number, found {value!r}")
    if not isinstance(log, bool):
        raise UserError(f"{where}.log: expected true/false, found {log!r}")
    if not high > low:
        raise UserError(f"{where}: expected high > low, found low = {low!r}, high = {high!r}")
    if log and low <= 0:
        raise UserError(f"{where}: a log range needs low > 0, found {low!r}")
    if "count" in spec:
        count = spec["count"]
        if not isinstance(count, int) or isinstance(count, bool) or count < 2:
            raise UserError(f"{where}.count: expected an integer >= 2, found {count!r}")
        grid = np.geomspace(low, high, count) if log else np.linspace(low, high, count)
        kind = int if field_.kind == (int,) else float
        return Axis(path, values=tuple(check(kind(v)) for v in grid))
    if method in ("grid", "zip"):
        raise UserError(f"{where}: method {method!r} needs values (a list, or low/high with count), found a range")
    if field_.kind == (int,):
        raise UserError(f"{where}: an integer key takes values or choices, not a continuous range")
    return Axis(path, low=float(low), high=float(high), log=log)


def _one_type(values: tuple, where: str) -> tuple:
    """Values of one column type: all strings, all true/false, all integers, or numbers (as floats)."""
    kinds = {bool if isinstance(v, bool) else int if isinstance(v, int) else float if isinstance(v, float)
             else str for v in values}
    if kinds <= {int, float}:
        return tuple(float(v) for v in values) if float in kinds else values
    if len(kinds) > 1:
        raise UserError(f"{where}: expected values of one type, found {sorted(k.__name__ for k in kinds)}")
    return values


def _check_params(sweep: Sweep) -> None:
    """Build the character, or the drum and its membrane, of the base with each distinct value (a
    range: both ends) of each ``character.*`` and ``drum.*`` axis, so a value that validates as a
    key but not as a body is reported before any work starts, whichever variant holds it."""
    builders = {"character": scenario_character, "drum": lambda s: scenario_membrane(s, scenario_drum(s))}
    for axis in sweep.axes:
        section = axis.path.split(".", 1)[0]
        if section not in builders:
            continue
        for value in dict.fromkeys(axis.values if axis.values is not None else (axis.low, axis.high)):
            try:
                builders[section](sweep.base.with_overrides({axis.path: value}))
            except UserError as exc:
                raise UserError(f"{sweep.source}: 'axes.{axis.path}' = {value!r}: {exc}") from None
