"""Run folders: read back what :meth:`~warp_percussion.pipeline.run.RunResult.save` wrote, and pick variants.

A run folder holds ``summary.json`` (settings, metrics, run facts), ``trajectories.npz`` (the
recorded arrays), ``strikes.parquet`` (one row per strike event) and ``strike_forces.npy`` (the
force history of each strike). :func:`load_run` rebuilds a :class:`~warp_percussion.pipeline.run.RunResult`
from them, with the characters and drums rebuilt from the saved settings, so that the outputs
(USD, renders, plots) work the same on a fresh run and on a folder written last week.
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import read_text
from ..pipeline.build import build_variants
from ..pipeline.run import RunResult, variant_scenarios
from ..pipeline.scenario import scenario_from_settings
from ..sim.strikes import STRIKE_COLUMNS

__all__ = [
    "FINITE_STRIKE_COLUMNS",
    "NON_NEGATIVE_STRIKE_COLUMNS",
    "REQUIRED_METRICS",
    "REQUIRED_TRAJECTORIES",
    "TRAJECTORY_AXES",
    "load_run",
    "select_variants",
    "variant_parameters",
]

REQUIRED_TRAJECTORIES = ("time", "tip", "tip_ref", "body_pos", "body_rot")
"""Arrays the outputs need from ``trajectories.npz``."""
REQUIRED_METRICS = ("tip_rms_error", "tip_max_error", "joint_rms_error", "diverged")
"""Metrics the outputs and the report need from ``summary.json``."""
TRAJECTORY_AXES = {
    "q": ("dofs",), "qd": ("dofs",), "tau": ("dofs",), "q_ref": ("dofs",), "tip": ("hands", 3),
    "tip_ref": ("hands", 3), "butt": ("hands", 3), "contact_force": ("hands", 3), "body_pos": ("bodies", 3),
    "body_rot": ("bodies", 4),
}
"""The axes after (variants, frames) of each recorded array: a count (arrays naming one agree on
it) or a fixed length (positions, quaternions)."""
FINITE_STRIKE_COLUMNS = ("variant", "hand", "time", "x", "y", "r", "theta", "world_x", "world_y", "world_z",
                         "velocity", "peak_force", "impulse", "duration", "bounces", "intended")
"""Strike columns every event has a number for (the match columns are NaN where unmatched)."""
NON_NEGATIVE_STRIKE_COLUMNS = ("variant", "hand", "time", "r", "peak_force", "impulse", "duration", "bounces",
                               "position_error")
"""Strike columns that are counts, indices, times or sizes."""


def variant_parameters(result) -> list[dict]:
    """Per variant, the scenario settings (``"key.path": value``) that differ between the variants
    of ``result``; empty dicts when every variant runs the same scenario."""
    scenarios = result.scenarios or [result.scenario] * result.variant_count
    distinct = {id(s): _flatten(s.data) for s in scenarios}
    flat = [distinct[id(s)] for s in scenarios]
    keys = sorted({k for f in distinct.values() for k in f})
    varying = [k for k in keys if len({json.dumps(f.get(k), sort_keys=True) for f in distinct.values()}) > 1]
    return [{k: f.get(k) for k in varying} for f in flat]


def _flatten(data: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def load_run(run_dir):
    """Read a run folder written by :meth:`RunResult.save`.

    Args:
        run_dir: The folder (``summary.json``, ``trajectories.npz``, ``strikes.parquet``,
            ``strike_forces.npy``).

    Returns:
        A :class:`~warp_percussion.pipeline.run.RunResult` whose scenario, characters and drums are rebuilt
        from the saved settings (each variant's own, when the run saved them, else the scenario's
        seeded copies as :func:`~warp_percussion.pipeline.run.variant_scenarios` makes them); its
        ``references`` are empty.

    Raises:
        UserError: The folder or a file is missing, unreadable or not what a run writes.
    """

    folder = Path(run_dir)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"RUN_DIR {str(folder)!r}: expected a run folder (written by `warp-percussion run ... --out`), "
                        "found a file")
    if not folder.is_dir():
        raise UserError(f"run folder {str(folder)!r} does not exist (write one with `warp-percussion run ... --out`)")
    summary_path = folder / "summary.json"
    summary = _read_summary(summary_path)
    scenario = scenario_from_settings(summary["settings"], source=str(summary_path),
                                      base_dir=Path(summary.get("source") or folder).parent)
    variants = int(summary["variants"])
    metrics = _read_metrics(summary, summary_path)
    trajectories = _read_trajectories(folder / "trajectories.npz", variants, scenario.sim.duration,
                                      metrics["diverged"].astype(bool))
    strikes = _read_strikes(folder / "strikes.parquet", variants, trajectories["tip"].shape[2], scenario.sim.duration)
    forces_path = folder / "strike_forces.npy"
    strike_forces = _read_array(forces_path, ndim=2)
    if strike_forces.shape[0] != len(strikes):
        raise UserError(f"{forces_path}: {strike_forces.shape[0]} rows, but strikes.parquet has {len(strikes)}")
    _check_finite(strike_forces, forces_path, "force windows", np.zeros(len(strike_forces), bool), "row")
    if isinstance(summary.get("variant_settings"), list) and len(summary["variant_settings"]) == variants:
        # a batch of different scenarios (run_scenarios): every variant's own settings
        scenarios = [scenario_from_settings(d, source=f"{summary_path} variant {v}", base_dir=scenario.base_dir)
                     for v, d in enumerate(summary["variant_settings"])]
    else:
        scenarios = variant_scenarios(scenario) if scenario.variants == variants else [scenario] * variants
    characters, drums, _, _ = build_variants(scenarios, with_references=False)
    if characters[0].dof_count != trajectories["body_pos"].shape[2]:
        raise UserError(f"{folder / 'trajectories.npz'}: body_pos has {trajectories['body_pos'].shape[2]} bodies but "
                        f"the saved settings build a character with {characters[0].dof_count}")
    return RunResult(
        trajectories=trajectories,
        metrics=metrics,
        scenario=scenario,
        characters=characters,
        drums=drums,
        references=[],
        reference_index=np.zeros(variants, np.int32),
        strikes=strikes,
        strike_forces=strike_forces,
        scenarios=scenarios,
        wall_time=float(summary.get("wall_time_s", 0.0)),
        info=dict(summary.get("info", {})),
        folder=folder,
    )


def _read_summary(path: Path) -> dict:
    if not path.is_file():
        raise UserError(f"{path}: missing; a run folder has summary.json and trajectories.npz")
    try:
        summary = json.loads(read_text(path, what="JSON file"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: not a readable JSON file ({exc})") from None
    if not isinstance(summary, dict):
        raise UserError(f"{path}: expected a JSON object, found {type(summary).__name__}")
    for key, kind in (("settings", dict), ("variants", int), ("metrics", dict)):
        if not isinstance(summary.get(key), kind) or isinstance(summary.get(key), bool):
            raise UserError(f"{path}: key {key!r} missing or not a {kind.__name__}; not a warp-percussion run summary")
    if summary["variants"] < 1:
        raise UserError(f"{path}: 'variants': expected an integer >= 1, found {summary['variants']}")
    return summary


def _read_metrics(summary: dict, path: Path) -> dict[str, np.ndarray]:
    """The per-variant metrics of a summary: numbers, one per variant, the required ones present."""
    variants = summary["variants"]
    missing = [k for k in REQUIRED_METRICS if k not in summary["metrics"]]
    if missing:
        raise UserError(f"{path}: 'metrics' lacks {', '.join(missing)}; not a complete run summary")
    metrics = {}
    for key, values in summary["metrics"].items():
        try:
            array = np.asarray(values) if isinstance(values, list) else np.zeros(0)
        except ValueError:  # ragged
            array = np.zeros(0)
        if array.shape != (variants,) or array.dtype.kind not in "biuf":
            raise UserError(f"{path}: 'metrics.{key}': expected {variants} number(s), one per variant, found "
                            f"{str(values)[:60]}")
        metrics[key] = array
    return metrics


def _read_trajectories(path: Path, variants: int, duration: float, diverged: np.ndarray) -> dict[str, np.ndarray]:
    """The recorded arrays, checked: a finite, increasing ``time`` axis [s] inside the run's ``duration``,
    every array (variants, frames, ...) with the trailing axes of :data:`TRAJECTORY_AXES`, finite for
    the variants that did not diverge (``diverged``, shape (variants,))."""
    if not path.is_file():
        raise UserError(f"{path}: missing; a run folder has summary.json and trajectories.npz")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise UserError(f"{path}: not a readable .npz file ({exc})") from None
    missing = [k for k in REQUIRED_TRAJECTORIES if k not in arrays]
    if missing:
        raise UserError(f"{path}: missing array(s) {', '.join(missing)}; found {', '.join(sorted(arrays))}")
    time = arrays["time"]
    if time.ndim != 1 or time.size < 1 or time.dtype.kind != "f":
        raise UserError(f"{path}: 'time': expected a 1-D float array of frame times [s], found {time.dtype} "
                        f"shape {time.shape}")
    _check_finite(time[None], path, "'time'", np.zeros(1, bool), "frame")
    steps = np.flatnonzero(np.diff(time) <= 0)
    if steps.size:
        raise UserError(f"{path}: 'time' does not increase at frame {steps[0] + 1} ({time[steps[0]]:g} s, then "
                        f"{time[steps[0] + 1]:g} s); expected increasing frame times")
    if time[0] < 0 or time[-1] > duration * (1 + 1e-9) + 1e-9:
        raise UserError(f"{path}: 'time' spans {time[0]:g}-{time[-1]:g} s, outside the run's 0-{duration:g} s "
                        "(sim.duration in summary.json)")
    frames = time.shape[0]
    sizes: dict[str, int] = {}
    for key, value in arrays.items():
        if key == "time":
            continue
        axes = TRAJECTORY_AXES.get(key)
        fits = value.shape[:2] == (variants, frames) and (axes is None or (
            value.ndim == 2 + len(axes) and all(a == n if isinstance(a, int) else sizes.setdefault(a, n) == n
                                                for a, n in zip(axes, value.shape[2:]))))
        if not fits:
            tail = "" if axes is None else ", " + ", ".join(str(a) for a in axes)
            raise UserError(f"{path}: {key!r} has shape {value.shape}, expected ({variants}, {frames}{tail}) "
                            f"for {variants} variant(s) and the {frames} frame(s) of 'time'")
        if value.dtype.kind not in "biuf":
            raise UserError(f"{path}: {key!r}: expected numbers, found {value.dtype}")
        _check_finite(value, path, repr(key), diverged, "variant")
    return arrays


def _check_finite(values: np.ndarray, path: Path, what: str, excused: np.ndarray, row: str) -> None:
    """Refuse NaN or infinite ``values`` (rows along axis 0, ``excused[i]``: row i may hold them)."""
    if not values.size:
        return
    bad = ~np.isfinite(values.reshape(len(values), -1)).all(axis=1) & ~excused
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise UserError(f"{path}: {what}: NaN or infinite values at {row} {first}"
                        + (" (which did not diverge)" if row == "variant" else "") + "; expected finite numbers")


def _read_strikes(path: Path, variants: int, hands: int, duration: float):
    """The strike table, checked: every column of :data:`~warp_percussion.sim.strikes.STRIKE_COLUMNS`,
    variants and hands that exist, onsets inside the run (0 to ``duration`` [s]), finite measures
    (:data:`FINITE_STRIKE_COLUMNS`), non-negative sizes (:data:`NON_NEGATIVE_STRIKE_COLUMNS`)."""
    import pandas as pd


    if not path.is_file():
        raise UserError(f"{path}: missing; a run folder has strikes.parquet (write it with RunResult.save)")
    try:
        strikes = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several unrelated types for a damaged file
        raise UserError(f"{path}: not a readable Parquet file ({exc})") from None
    missing = [c for c in STRIKE_COLUMNS if c not in strikes.columns]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)}")
    for column in STRIKE_COLUMNS:
        if column == "surface":
            continue
        values = strikes[column].to_numpy()
        if values.dtype.kind not in "biuf":
            raise UserError(f"{path}: column {column!r}: expected numbers, found {values.dtype}")
        row = np.flatnonzero(~np.isfinite(values))
        if column in FINITE_STRIKE_COLUMNS and row.size:
            raise UserError(f"{path}: column {column!r} holds {values[row[0]]} at row {row[0]}; expected finite numbers")
        row = np.flatnonzero(values < 0)
        if column in NON_NEGATIVE_STRIKE_COLUMNS and row.size:
            raise UserError(f"{path}: column {column!r} holds {values[row[0]]:g} at row {row[0]}; expected a value >= 0")
    checks = (("variant", strikes["variant"] < variants, f"a variant index in 0-{variants - 1}"),
              ("hand", strikes["hand"] < hands, f"a hand index in 0-{hands - 1}"),
              ("intended", strikes["intended"] >= -1, "an intended strike index, or -1"),
              ("time", strikes["time"] <= duration * (1 + 1e-9) + 1e-9,
               f"an onset inside the run, 0-{duration:g} s (sim.duration in summary.json)"),
              ("surface", strikes["surface"].isin(("head", "rim")), "'head' or 'rim'"))
    for column, ok, expected in checks:
        row = np.flatnonzero(~ok.to_numpy())
        if row.size:
            value = strikes[column].to_numpy(dtype=object)[row[0]]
            raise UserError(f"{path}: column {column!r} holds {value!r} at row {row[0]}; "
                            f"expected {expected}")
    return strikes


def _read_array(path: Path, ndim: int) -> np.ndarray:
    if not path.is_file():
        raise UserError(f"{path}: missing; a run folder has strike_forces.npy (write it with RunResult.save)")
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise UserError(f"{path}: not a readable .npy file ({exc})") from None
    if array.ndim != ndim:
        raise UserError(f"{path}: expected a {ndim}-D array, found shape {array.shape}")
    return array


_RANGE = re.compile(r"^(\d+)(?:-(\d+))?$")


def select_variants(spec, count: int) -> list[int]:
    """Parse a variant selection such as ``"0,3,5-9"``, ``"all"`` or ``"first:8"``.

    Args:
        spec: Comma-separated indices and inclusive ranges ``a-b``, ``all`` or ``first:N``, or a
            sequence of indices; ``None`` means all.
        count: Number of variants in the run.

    Returns:
        Variant indices, in the order given, without repeats.

    Raises:
        UserError: Bad syntax, an empty selection, or an index outside ``0 .. count-1``.
    """
    if spec is not None and not isinstance(spec, str):
        chosen = list(dict.fromkeys(int(v) for v in spec))
        if not chosen or not all(0 <= v < count for v in chosen):
            raise UserError(f"variants {chosen}: expected one or more indices in 0-{count - 1}")
        return chosen
    if spec is None or spec.strip() == "all":
        return list(range(count))
    text = spec.strip()
    if text.startswith("first:"):
        n = text[len("first:"):]
        if not n.isdigit() or int(n) < 1:
            raise UserError(f"--variants {spec!r}: expected first:N with N >= 1")
        return list(range(min(int(n), count)))
    chosen: list[int] = []
    for part in text.split(","):
        match = _RANGE.match(part.strip())
        if not match:
            raise UserError(f"--variants {spec!r}: {part.strip()!r} is not an index or a range a-b; "
                            "expected e.g. 0,3,5-9 or all or first:8")
        lo = int(match.group(1))
        hi = int(match.group(2)) if match.group(2) is not None else lo
        if hi < lo:
            raise UserError(f"--variants {spec!r}: range {part.strip()!r} runs backwards")
        if hi >= count:
            raise UserError(f"--variants {spec!r}: index {hi} out of range; the run has {count} variant(s) "
                            f"(0-{count - 1})")
        chosen += [i for i in range(lo, hi + 1) if i not in chosen]
    return chosen
