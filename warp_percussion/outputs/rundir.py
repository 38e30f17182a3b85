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

__all__ = ["REQUIRED_METRICS", "REQUIRED_TRAJECTORIES", "load_run", "select_variants", "variant_parameters"]

REQUIRED_TRAJECTORIES = ("time", "tip", "tip_ref", "body_pos", "body_rot")
"""Arrays the outputs need from ``trajectories.npz``."""
REQUIRED_METRICS = ("tip_rms_error", "tip_max_error", "joint_rms_error", "diverged")
"""Metrics the outputs and the report need from ``summary.json``."""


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
    trajectories = _read_trajectories(folder / "trajectories.npz", summary["variants"])
    scenario = scenario_from_settings(summary["settings"], source=str(summary_path),
                                      base_dir=Path(summary.get("source") or folder).parent)
    variants = int(summary["variants"])
    metrics = _read_metrics(summary, summary_path)
    strikes = _read_strikes(folder / "strikes.parquet", variants)
    forces_path = folder / "strike_forces.npy"
    strike_forces = _read_array(forces_path, ndim=2)
    if strike_forces.shape[0] != len(strikes):
        raise UserError(f"{forces_path}: {strike_forces.shape[0]} rows, but strikes.parquet has {len(strikes)}")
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


def _read_trajectories(path: Path, variants: int) -> dict[str, np.ndarray]:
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
    frames = arrays["time"].shape[0]
    for key, value in arrays.items():
        if key != "time" and value.shape[:2] != (variants, frames):
            raise UserError(f"{path}: {key!r} has shape {value.shape}, expected ({variants}, {frames}, ...) "
                            f"for {variants} variant(s) and {frames} frame(s)")
    return arrays


def _read_strikes(path: Path, variants: int):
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
    bad = strikes["variant"][(strikes["variant"] < 0) | (strikes["variant"] >= variants)]
    if len(bad):
        raise UserError(f"{path}: variant index {int(bad.iloc[0])} out of range for {variants} variant(s)")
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
