"""Synthetic strike datasets: a sweep's variants run in shards and written to a folder.

A dataset folder keeps one table per subfolder, so pandas, pyarrow, polars and duckdb read a table
by its folder name (``pd.read_parquet("data/a/strikes")``), and the arrays and markers beside them::

    manifest.json                 scenario and sweep text, seeds, versions, variant count, shards, schema
    strikes/part-00000.parquet    one row per strike: the strike columns, then the variant's parameters
    variants/part-00000.parquet   one row per variant: its parameters, then its summary metrics
    trajectories/part-00000.npz   (outputs.trajectories) downsampled trajectories, float32, variant-major
    forces/part-00000.npy         (outputs.force_windows) per-strike normal force windows, float32
    audio/part-00000.npy          (outputs.strike_audio) per-strike sound clips, float32, unnormalised
    shards/part-00000.done        completion marker with the sha256 of the shard's files, written last

Each Parquet column carries its unit and, for a variant parameter, its scenario key in the field
metadata of the schema (``unit``, ``scenario_key``). Shard ``k`` holds variants ``k·batch_size``
to ``(k+1)·batch_size − 1``. Every file appears whole (temporary name, then ``os.replace``), and a
shard counts as done only once its marker exists and its files match the marker's digests, so a
run killed at any point (even by SIGKILL) is finished by ``resume=True``, which runs the missing
or damaged shards only. One process writes a folder at a time (an exclusive lock on
``.lock`` for the whole run). Files are written deterministically (no timestamps inside), so a
resumed run, a run split differently across threads and a run on a Ray cluster give the same
bytes, shard for shard.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import shutil
import time
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.errors import UserError
from ..core.files import LOCK_NAME, atomic_write, exclusive_lock, json_default, read_text
from ..core.memory import REFERENCE_RATE, Estimate, check_memory, recorded_floats, reference_floats
from ..core.progress import progress_reporter
from ..pipeline.build import batch_groups, scenario_character, scenario_drum, scenario_references
from ..pipeline.rehearsal import rehearses
from ..pipeline.run import METRIC_UNITS, memory_estimate, run_scenarios
from ..pipeline.scenario import field_unit
from ..pipeline.sweep import Sweep
from ..sim.simulator import SimOptions
from ..sim.strikes import STRIKE_COLUMNS, STRIKE_UNITS
from .audiofiles import SIGNAL_UNITS, run_strike_clips
from .cluster import ray_session

__all__ = [
    "CPU_BATCH_BYTES",
    "CUDA_BATCH_BYTES",
    "FORMAT",
    "FORMAT_VERSION",
    "KINDS",
    "MANIFEST",
    "MANIFEST_BYTES_PER_SHARD",
    "MARKERS",
    "STAGE_COUNT",
    "build_manifest",
    "build_shard",
    "default_batch_size",
    "load_dataset",
    "load_variants",
    "run_sweep",
    "shard_files",
    "sweep_memory_estimate",
]

log = logging.getLogger("warp_percussion")

FORMAT = "warp-percussion-dataset"
FORMAT_VERSION = 2
"""2: one subfolder per table (1: every shard's files side by side)."""
MANIFEST = "manifest.json"
STAGE_COUNT = 3
"""Stages in which the progress of a batch of variants is reported: references built, simulated, written."""
CPU_BATCH_BYTES = 256 * 2**20
"""Host memory one CPU batch's recording may take [bytes]; sizes the default batch."""
CUDA_BATCH_BYTES = 2 * 2**30
"""Device memory one CUDA batch's recording may take [bytes]."""
KINDS = {"strikes": "parquet", "variants": "parquet", "trajectories": "npz", "forces": "npy", "audio": "npy"}
"""The files of a shard: kind (also its subfolder) -> suffix."""
MARKERS = "shards"
"""Subfolder of the completion markers."""
MANIFEST_BYTES_PER_SHARD = 4000
"""Memory one shard's entry in the manifest takes while it is built and written [bytes] (3.3 kB measured)."""


def shard_files(index: int) -> dict[str, str]:
    """Paths (relative to the dataset folder) of shard ``index``'s files by kind, and its marker (``"shard"``)."""
    files = {kind: f"{kind}/part-{index:05d}.{suffix}" for kind, suffix in KINDS.items()}
    return files | {"shard": f"{MARKERS}/part-{index:05d}.done"}


def default_batch_size(sweep: Sweep, device: str) -> int:
    """Variants per shard: as many as fit the recording (and, for a rehearsed sweep, each variant's
    own reference) into :data:`CPU_BATCH_BYTES` (or :data:`CUDA_BATCH_BYTES` on a GPU), at least 16
    and at most 4096 (CPU) or 65536 (CUDA)."""
    s = sweep.base
    frames = int(s.sim.duration * s.sim.record_rate) + 1
    dof, hands = 16, 2  # sized for the largest preset, so the figure holds for any character
    floats = frames * recorded_floats(dof, hands)
    if rehearses(s):
        floats += (int(s.sim.duration * REFERENCE_RATE) + 1) * reference_floats(dof, hands)
    cuda = str(device).startswith("cuda")
    budget, ceiling = (CUDA_BATCH_BYTES, 65536) if cuda else (CPU_BATCH_BYTES, 4096)
    size = budget // (floats * (4 if cuda else 12))  # float32 on the device; + float64 copy on the host
    return int(min(max(size, 16), ceiling, sweep.variant_count))


def build_manifest(sweep: Sweep, batch_size: int) -> dict:
    """The manifest of a dataset: everything that defines its content, no timestamps."""

    base = sweep.base
    shard_count = -(-sweep.variant_count // batch_size)
    outputs = base.outputs
    written = {"strikes": outputs.strikes, "variants": True, "trajectories": outputs.trajectories,
               "forces": outputs.force_windows, "audio": outputs.strike_audio}
    kinds = [kind for kind, on in written.items() if on]
    parameters = {a.path: _dtype_name(a) for a in sweep.axes} | {"seed": "int64"}
    versions = {"warp-percussion": __version__,  # this tree's, installed or not
                **{name: _version(name) for name in ("warp-lang", "numpy", "pandas", "pyarrow")}}
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "scenario": {"source": Path(base.source).name, "text": base.text, "settings": base.data},
        "sweep": {
            "source": Path(sweep.source).name, "text": sweep.text, "method": sweep.method, "seed": sweep.seed,
            "set": sweep.fixed,
            "axes": [{"path": a.path, "values": list(a.values) if a.values is not None else None, "low": a.low,
                      "high": a.high, "log": a.log} for a in sweep.axes],
        },
        "seeds": "variant i runs with scenario seed warp_percussion.pipeline.sweep.variant_seed(sweep.seed, i)",
        "variant_count": sweep.variant_count,
        "batch_size": batch_size,
        "shard_count": shard_count,
        "shards": [{"index": k, "variants": [k * batch_size, min((k + 1) * batch_size, sweep.variant_count)],
                    "files": [shard_files(k)[kind] for kind in kinds]} for k in range(shard_count)],
        "schema": {
            "strikes": {"columns": list(STRIKE_COLUMNS) + list(parameters),
                        "doc": "strike columns of warp_percussion.sim.strikes.STRIKE_COLUMNS (variant = global "
                               "variant index), then the variant's parameters", "parameters": parameters}
            if outputs.strikes else None,
            "variants": {"columns": ["variant", *parameters, "<metrics of warp_percussion.pipeline.run.RunResult>"],
                         "parameters": parameters},
            "trajectories": {"doc": "npz: time (frames,) [s], variant (V,), and each trajectory of "
                                    "warp_percussion.pipeline.run.TRAJECTORY_KEYS as float32 (V, frames, ...)",
                             "rate": outputs.trajectory_rate or base.sim.record_rate}
            if outputs.trajectories else None,
            "forces": {"doc": "npy float32 (strikes, window): normal force [N] of each strike row from its "
                              "onset, at the run's force rate (variants/part-*.parquet: force_rate)"}
            if outputs.force_windows else None,
            "audio": {"doc": "npy float32 (strikes, samples): each strike row's sound alone on a head at rest, "
                             "from its onset (warp_percussion.sound.synthesis.run_strike_clips; rim shots silent), "
                             "unnormalised: " + SIGNAL_UNITS, "sample_rate": base.audio.sample_rate,
                      "clip_duration": base.audio.clip_duration}
            if outputs.strike_audio else None,
        },
        "versions": versions,
    }


def _dtype_name(axis) -> str:
    if axis.values is None:
        return "float64"
    return {bool: "bool", int: "int64", float: "float64", str: "string"}[type(axis.values[0])]


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def run_sweep(
    sweep: Sweep,
    out_dir,
    *,
    batch_size: int | None = None,
    resume: bool = False,
    executor: str = "local",
    address: str | None = None,
    device: str | None = None,
    progress=None,
    memory_limit: int | None = None,
    stages=None,
) -> dict:
    """Run every variant of ``sweep`` and write the dataset folder ``out_dir``.

    Args:
        sweep: A loaded sweep (:func:`warp_percussion.pipeline.sweep.load_sweep`).
        out_dir: Dataset folder; must be new or empty unless ``resume``.
        batch_size: Variants per shard (default: the sweep's ``batch_size``, else sized to the device).
        resume: Finish the missing (or damaged) shards of an interrupted run of the same sweep.
        executor: ``"local"`` (this process) or ``"ray"`` (one task per shard on a Ray cluster).
        address: Ray cluster address (default: ``RAY_ADDRESS`` or a new local instance).
        device: Warp device (default: the scenario's ``sim.device``; Ray workers with a GPU use it).
        progress: ``True`` for a progress bar, or a callback ``progress(variants)`` (see
            :mod:`warp_percussion.core.progress`): once at the start with the variants already done
            by an earlier run, then as each batch of variants gets its references built, simulated
            and written, a third of the batch's variants each (Ray: all after the shard is
            written); the amounts are fractional.
        memory_limit: Refuse a sweep whose shards (or expansion) would need more memory [bytes]
            (see :func:`sweep_memory_estimate`); None: no limit.
        stages: Optional callback ``stages(name, seconds)`` of the local executor's stages (see
            :func:`~warp_percussion.pipeline.run.run_scenarios`, plus ``"writing"``: serialising
            and writing the shard files).

    Returns:
        A summary: ``variant_count``, ``shard_count``, ``shards_run``, ``shards_skipped``,
        ``shards_repaired`` (done shards whose files no longer matched their marker, run again),
        ``strike_count`` (of the shards run), ``wall_time_s``, ``out_dir``, ``batch_size``.

    Raises:
        UserError: Bad input, a folder that is not this sweep's, or another process writing it.
    """
    if executor not in ("local", "ray"):
        raise UserError(f"--executor: expected 'local' or 'ray', found {executor!r}")
    if batch_size is not None and batch_size < 1:
        raise UserError(f"--batch-size: expected an integer >= 1, found {batch_size}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {str(out)!r}: expected a dataset folder, found a file")
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {str(out)!r}: cannot create the dataset folder: {exc.strerror}") from None
    with exclusive_lock(out, "sweep"):
        try:
            return _run_locked(sweep, out, batch_size, resume, executor, address, device, progress, memory_limit,
                               stages)
        except BaseException:
            if created and not any((out / MARKERS).glob("*.done")):
                shutil.rmtree(out, ignore_errors=True)  # nothing came of it: leave no folder behind
            raise


def _run_locked(sweep, out: Path, batch_size, resume, executor, address, device, progress, memory_limit,
                stages) -> dict:
    """:func:`run_sweep` once the folder is locked."""
    local_device = device or sweep.base.sim.device
    old_manifest = _resumable_manifest(out) if resume else None
    if not resume and any(p.name != LOCK_NAME for p in out.iterdir()):
        raise UserError(f"--out {str(out)!r}: exists and is not empty; pass --resume to finish an interrupted run of "
                        "this sweep there, or choose a new folder")
    if old_manifest is not None:
        batch_size = batch_size or old_manifest.get("batch_size")
    batch_size = batch_size or sweep.batch_size or default_batch_size(sweep, local_device)
    if memory_limit is not None:
        check_memory(sweep_memory_estimate(sweep, batch_size), memory_limit, f"sweep {Path(sweep.source).name}")
    _preflight(sweep)
    manifest = build_manifest(sweep, batch_size)
    if old_manifest is not None:
        _check_same_dataset(old_manifest, manifest, out)
        manifest = old_manifest  # kept as the first run wrote it
    _remove_temporaries(out)
    if manifest is not old_manifest:
        text = json.dumps(manifest, indent=2, sort_keys=True, default=json_default)
        atomic_write(out / MANIFEST, lambda f: f.write(text.encode()))
    shards = manifest["shards"]
    todo, repaired = [], 0
    for shard in shards:
        problem = _shard_problem(out, shard)
        if problem is not None:
            if problem != "not written":
                log.warning("%s: shard %d: %s; running it again", out, shard["index"], problem)
                (out / shard_files(shard["index"])["shard"]).unlink(missing_ok=True)
                repaired += 1
            todo.append(shard["index"])
    done_variants = sum(s["variants"][1] - s["variants"][0] for s in shards if s["index"] not in todo)
    start = time.perf_counter()
    strike_count = 0
    with progress_reporter(progress, sweep.variant_count, "variant", description=Path(sweep.source).stem) as report:
        if report:
            report(done_variants)
        if executor == "local":
            results = (build_shard(sweep, k, batch_size, local_device, progress=report, stages=stages) for k in todo)
        else:
            results = _ray_shards(sweep, todo, batch_size, address, device)
        for k, files in results:
            written = time.perf_counter()
            _write_shard(out, k, files)
            strike_count += files.pop("_strike_count")
            if stages:
                stages("writing", time.perf_counter() - written)
            if report:
                lo, hi = shards[k]["variants"]
                report((hi - lo) / STAGE_COUNT if executor == "local" else hi - lo)
    return {"variant_count": sweep.variant_count, "shard_count": len(shards), "shards_run": len(todo),
            "shards_skipped": len(shards) - len(todo), "shards_repaired": repaired, "strike_count": strike_count,
            "wall_time_s": time.perf_counter() - start, "out_dir": str(out), "batch_size": batch_size}


def sweep_memory_estimate(sweep: Sweep, batch_size: int) -> Estimate:
    """What a sweep allocates at once: one shard's batch (at the swept extremes of duration, rates
    and strike capacity), the Latin strata of every variant and the manifest's shard list."""
    worst = {}
    for axis in sweep.axes:
        if axis.path in ("sim.duration", "sim.record_rate", "sim.strike_capacity", "sim.dt", "reference.rate",
                         "reference.duration"):
            values = axis.values if axis.values is not None else (axis.low, axis.high)
            worst[axis.path] = min(values) if axis.path == "sim.dt" else max(values)
    estimate = memory_estimate(sweep.base.with_overrides(worst), variants=min(batch_size, sweep.variant_count))
    estimate = Estimate(estimate.parts, "sweep.batch_size (--batch-size), " + estimate.drivers)
    shards = -(-sweep.variant_count // batch_size)
    extra = {"manifest": float(shards) * MANIFEST_BYTES_PER_SHARD}
    if sweep.method == "latin":
        extra["latin strata"] = float(sweep.variant_count) * len(sweep.axes) * (4 + 8)
    return estimate + Estimate(extra, "sweep.samples or the axes' lengths")


def _preflight(sweep: Sweep) -> None:
    """Build variant 0 completely (character, drum, reference), so bad input stops the run before
    any file is written (every axis value was checked by :func:`~warp_percussion.pipeline.sweep.load_sweep`).
    A gesture out of its body's reach is not bad input: the variant is flagged in ``reach_error``
    and the others carry on, as in every shard."""

    scenario = sweep.scenario(0)
    scenario_references([scenario], [scenario_character(scenario)], [scenario_drum(scenario)], strict_reach=False)
    outputs = sweep.base.outputs
    if outputs.trajectories and any(a.path == "sim.duration" for a in sweep.axes):
        raise UserError(f"{sweep.source}: 'axes.sim.duration': trajectories need one time grid; set "
                        "\"outputs.trajectories\" = false in [set] to sweep the duration")


def _resumable_manifest(out: Path) -> dict | None:
    """The manifest of an interrupted run in ``out``, or None where there is nothing to resume (no
    manifest, and nothing but temporary files of a run killed while writing it)."""
    path = out / MANIFEST
    if not path.is_file():
        leftovers = sorted(p for p in out.rglob("*") if p.is_file() and not p.name.startswith("."))
        if leftovers:
            raise UserError(f"--out {str(out)!r}: has no {MANIFEST} but holds {leftovers[0].relative_to(out)}; not a "
                            "dataset folder that --resume can finish: choose a new folder")
        return None  # killed before (or while) its manifest was written: start afresh
    try:
        manifest = json.loads(read_text(path, what="JSON file"))
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: not a readable JSON file ({exc}); choose a new folder") from None
    _check_format(manifest, path)
    return manifest


def _check_format(manifest, path: Path) -> None:
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise UserError(f"{path}: not a {FORMAT} manifest")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise UserError(f"{path}: format version {manifest.get('format_version')!r}, expected {FORMAT_VERSION} "
                        "(written by another version of warp-percussion): run the sweep again into a new folder")
    if not isinstance(manifest.get("shards"), list) or not all(
            isinstance(s, dict) and {"index", "variants", "files"} <= set(s) for s in manifest["shards"]):
        raise UserError(f"{path}: 'shards' missing or malformed; not a complete {FORMAT} manifest")


def _remove_temporaries(out: Path) -> None:
    """Delete the temporary files (``.name.<hex>.suffix``) that killed writers left; the caller
    holds the folder's lock, so no live writer owns them."""
    for folder in [out, *(out / kind for kind in (*KINDS, MARKERS))]:
        if folder.is_dir():
            for stale in folder.glob(".*"):
                if stale.name != LOCK_NAME and stale.is_file():
                    stale.unlink()


def _check_same_dataset(old: dict, new: dict, out: Path) -> None:
    """The inputs that define a dataset's content must match (the scenario's and the sweep's text, the
    seed, the sharding); defaults a newer package adds to the settings do not count."""
    fields = {
        "scenario text": (old["scenario"].get("text"), new["scenario"]["text"]),
        "sweep text": (old["sweep"].get("text"), new["sweep"]["text"]),
        "sweep seed": (old["sweep"].get("seed"), new["sweep"]["seed"]),
        "variant count": (old.get("variant_count"), new["variant_count"]),
        "batch size": (old.get("batch_size"), new["batch_size"]),
    }
    for name, (was, now) in fields.items():
        if was != now:
            detail = _first_difference(was, now) if isinstance(was, str) and isinstance(now, str) else \
                f"{was!r} there, {now!r} now"
            raise UserError(f"{out / MANIFEST}: the {name} differs from this sweep's ({detail}); --resume finishes "
                            "the same sweep only (same file, seed and batch size): choose a new folder")
    if old.get("versions") != new.get("versions"):
        log.warning("%s was started with other package versions (%s, now %s)", out, old.get("versions"),
                    new.get("versions"))


def _first_difference(was: str, now: str) -> str:
    """Where two texts first differ: ``line 3: 'a = 1' there, 'a = 2' now``."""
    old_lines, new_lines = was.splitlines(), now.splitlines()
    for number, (a, b) in enumerate(zip(old_lines + [""], new_lines + [""]), start=1):
        if a != b:
            return f"line {number}: {a.strip()!r} there, {b.strip()!r} now"
    return "line endings differ"


def _shard_problem(out: Path, shard: dict) -> str | None:
    """None when ``shard`` is done: its marker exists and each of its files matches the sha256 the
    marker records; else what is wrong (``"not written"`` when it has no marker)."""
    marker = out / shard_files(shard["index"])["shard"]
    if not marker.is_file():
        return "not written"
    try:
        digests = json.loads(marker.read_text())["files"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
        return f"its marker {marker.relative_to(out)} is unreadable"
    for name in shard["files"]:
        path = out / name
        if not path.is_file():
            return f"{name} is missing"
        if not isinstance(digests, dict) or digests.get(name) != _sha256(path):
            return f"{name} does not match the sha256 its marker records (damaged or truncated)"
    return None


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_shard(out: Path, index: int, files: dict) -> None:
    names = shard_files(index)
    digests = {}
    for kind in KINDS:
        if kind in files:
            (out / kind).mkdir(exist_ok=True)
            atomic_write(out / names[kind], lambda f, data=files[kind]: f.write(data))
            digests[names[kind]] = hashlib.sha256(files[kind]).hexdigest()
    marker = json.dumps({"files": digests}, indent=1, sort_keys=True).encode()
    (out / MARKERS).mkdir(exist_ok=True)
    atomic_write(out / names["shard"], lambda f: f.write(marker))


def build_shard(sweep: Sweep, index: int, batch_size: int, device: str, *, progress=None,
                stages=None) -> tuple[int, dict]:
    """Run shard ``index`` and serialise it: ``(index, {kind: bytes, "_strike_count": n})``.

    Variants that can share a kernel (:func:`warp_percussion.pipeline.build.batch_groups`) run as one
    batch each, recording frame by frame only what the shard writes (without ``outputs.trajectories``:
    :data:`~warp_percussion.pipeline.run.RESULT_KEYS`); the tables come out ordered by variant index. ``progress`` and ``stages``: see
    :func:`run_sweep` (this reports the references and the simulation of each batch).
    """
    import pandas as pd

    lo, hi = index * batch_size, min((index + 1) * batch_size, sweep.variant_count)
    params = [sweep.variant(i) for i in range(lo, hi)]
    scenarios = sweep.scenarios(lo, hi, variants=params)
    outputs = sweep.base.outputs
    recorded = None if outputs.trajectories else ()  # without trajectories: what the metrics read only
    strikes, forces, variants, trajectories, clips = [], [], [], [], []
    for members in batch_groups(scenarios):
        batch = [scenarios[i] for i in members]
        on_steps, on_stage = _batch_reports(batch, progress, stages)
        result = run_scenarios(batch, device=device, progress=on_steps, stages=on_stage, strict_reach=False,
                               recorded=recorded)
        global_index = np.asarray(members, np.int64) + lo
        table = result.strikes.copy()
        local_variant = table["variant"].to_numpy()
        table["variant"] = global_index[local_variant]
        for name in sweep.parameter_names:
            table[name] = [params[members[v]][name] for v in local_variant]
        strikes.append(table)
        forces.append(result.strike_forces.astype(np.float32))
        metrics = pd.DataFrame({"variant": global_index,
                                **{n: [params[i][n] for i in members] for n in sweep.parameter_names},
                                **{k: np.asarray(v) for k, v in result.metrics.items()}})
        metrics["force_rate"] = float(result.info.get("force_rate", np.nan))
        variants.append(metrics)
        if outputs.trajectories:
            trajectories.append((global_index, _downsample(result, outputs.trajectory_rate)))
        if outputs.strike_audio:
            clips.append(run_strike_clips(result))
    serialising = time.perf_counter()
    variants_table = pd.concat(variants, ignore_index=True)
    order = np.argsort(variants_table["variant"].to_numpy(), kind="stable")
    files = {"variants": _parquet_bytes(_typed(variants_table.iloc[order], sweep), sweep)}
    strike_table = pd.concat(strikes, ignore_index=True)
    strike_order = np.argsort(strike_table["variant"].to_numpy(), kind="stable")
    if outputs.strikes:
        files["strikes"] = _parquet_bytes(_typed(strike_table.iloc[strike_order], sweep), sweep)
    if outputs.force_windows:
        files["forces"] = _npy_bytes(_pad_concat(forces)[strike_order])
    if outputs.trajectories:
        files["trajectories"] = _npz_bytes(_merge_trajectories(trajectories, sweep))
    if outputs.strike_audio:
        files["audio"] = _npy_bytes(_pad_concat(clips)[strike_order])
    files["_strike_count"] = len(strike_table)
    if stages:
        stages("writing", time.perf_counter() - serialising)
    return index, files


def _batch_reports(batch: list, progress, stages):
    """``run_scenarios``'s ``progress`` and ``stages`` callbacks for one batch: stages passed on, and
    a third of the batch's variants reported when its references are built, a third over its steps."""
    steps = SimOptions(dt=batch[0]["sim.dt"], duration=batch[0]["sim.duration"]).step_count

    def on_stage(name, seconds):
        if stages:
            stages(name, seconds)
        if progress and name == "references":
            progress(len(batch) / STAGE_COUNT)

    def on_steps(variant_steps):
        if variant_steps:
            progress(variant_steps / steps / STAGE_COUNT)

    return (on_steps if progress else None), on_stage


def _pad_concat(parts: list[np.ndarray]) -> np.ndarray:
    """Row blocks (rows, width_k) stacked into (sum of rows, max width), each zero-padded on the right."""
    width = max(p.shape[1] for p in parts)
    return np.concatenate([np.pad(p, ((0, 0), (0, width - p.shape[1]))) for p in parts])


def _typed(table, sweep: Sweep):
    """Parameter columns with the dtype the manifest names, whatever values this shard happened to hold."""
    table = table.reset_index(drop=True)
    for axis in sweep.axes:
        dtype = _dtype_name(axis)
        table[axis.path] = table[axis.path].astype("str" if dtype == "string" else dtype)
    table["seed"] = table["seed"].astype("int64")
    return table


def _downsample(result, rate: float | None) -> dict:
    """Every k-th recorded frame, k = round(record_rate / rate); arrays as float32."""
    record_rate = result.info["record_rate"]
    step = max(1, int(round(record_rate / rate))) if rate else 1
    traj = result.trajectories
    arrays = {"time": traj["time"][::step]}
    arrays.update({k: np.ascontiguousarray(v[:, ::step], dtype=np.float32) for k, v in traj.items() if k != "time"})
    return arrays


def _merge_trajectories(parts: list, sweep: Sweep) -> dict:
    times = [p["time"] for _, p in parts]
    if any(t.shape != times[0].shape or not np.allclose(t, times[0]) for t in times):
        raise UserError(f"{sweep.source}: the swept time step or recording rate gives variants different trajectory "
                        "frame times; set \"outputs.trajectory_rate\" to a common divisor, or turn trajectories off")
    index = np.concatenate([g for g, _ in parts])
    order = np.argsort(index, kind="stable")
    merged = {"time": times[0], "variant": index[order]}
    for key in parts[0][1]:
        if key != "time":
            merged[key] = np.concatenate([p[key] for _, p in parts])[order]
    return merged


def _parquet_bytes(table, sweep: Sweep) -> bytes:
    """A Parquet file of ``table`` whose schema carries each column's ``unit`` and, for a variant
    parameter, its ``scenario_key`` (field metadata); text columns (and columns without rows) are
    typed ``string``, so every shard of a table has one schema."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    units = STRIKE_UNITS | METRIC_UNITS | {"force_rate": "Hz"}
    fields = []
    for f in arrow.schema:
        meta = {}
        if f.name in sweep.parameter_names:
            meta["scenario_key"] = f.name
            unit = field_unit(f.name)
        else:
            unit = units.get(f.name)
        if unit:
            meta["unit"] = unit
        fields.append(pa.field(f.name, pa.string() if pa.types.is_null(f.type) or pa.types.is_large_string(f.type) else f.type, metadata=meta or None))
    arrow = arrow.cast(pa.schema(fields, metadata=arrow.schema.metadata))
    buffer = io.BytesIO()
    pq.write_table(arrow, buffer, compression="zstd")
    return buffer.getvalue()


def _npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _npz_bytes(arrays: dict) -> bytes:
    """An ``.npz`` (``np.load`` reads it) with fixed member timestamps, so equal arrays give equal bytes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with archive.open(info, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.ascontiguousarray(array), allow_pickle=False)
    return buffer.getvalue()


def _ray_shards(sweep: Sweep, todo: list[int], batch_size: int, address: str | None, device: str | None):
    """Yield ``(index, files)`` of each shard in ``todo`` as Ray tasks finish (a bounded number in flight)."""
    with ray_session(address) as ray:
        resources = ray.cluster_resources()
        gpus = int(resources.get("GPU", 0))
        options = {"num_gpus": 1} if gpus and device is None else {"num_cpus": 1}
        window = 2 * max(gpus if "num_gpus" in options else int(resources.get("CPU", 1)), 1)
        task = ray.remote(_ray_build_shard).options(**options)
        sweep_ref = ray.put(sweep)
        pending, queue = [], list(todo)
        while queue or pending:
            while queue and len(pending) < window:
                pending.append(task.remote(sweep_ref, queue.pop(0), batch_size, device))
            ready, pending = ray.wait(pending, num_returns=1)
            yield ray.get(ready[0])


def _ray_build_shard(sweep: Sweep, index: int, batch_size: int, device: str | None):
    """A Ray task: one shard on this worker's device (its GPU if Ray gave it one, else the CPU)."""
    import warp as wp

    wp.config.quiet = True
    if device is None:
        import ray

        device = "cuda:0" if ray.get_gpu_ids() else "cpu"
    return build_shard(sweep, index, batch_size, device)


def _read_manifest(path: Path) -> dict:
    """The manifest of a finished dataset (every shard's marker and files present)."""
    manifest_path = path / MANIFEST
    if not manifest_path.is_file():
        raise UserError(f"{path}: not a dataset folder (no {MANIFEST})")
    try:
        manifest = json.loads(read_text(manifest_path, what="JSON file"))
    except json.JSONDecodeError as exc:
        raise UserError(f"{manifest_path}: not a readable JSON file ({exc})") from None
    _check_format(manifest, manifest_path)
    missing = [s["index"] for s in manifest["shards"] if not (path / shard_files(s["index"])["shard"]).is_file()
               or not all((path / name).is_file() for name in s["files"])]
    if missing:
        raise UserError(f"{path}: {len(missing)} of {len(manifest['shards'])} shards are missing (first: {missing[0]});"
                        " finish the run with `warp-percussion sweep ... --resume`")
    return manifest


def _shard_bytes(folder: Path, shard: dict, kind: str, verify: bool) -> io.BytesIO:
    """The bytes of one of a shard's files; with ``verify``, checked against the sha256 its marker records."""
    names = shard_files(shard["index"])
    data = (folder / names[kind]).read_bytes()
    if verify:
        marker = folder / names["shard"]
        try:
            recorded = json.loads(marker.read_text())["files"][names[kind]]
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
            recorded = None
        if recorded != hashlib.sha256(data).hexdigest():
            raise UserError(f"{folder / names[kind]}: shard {shard['index']} changed since the sweep wrote it (its "
                            f"sha256 does not match {names['shard']}); `warp-percussion sweep ... --resume` into "
                            "this folder runs it again, verify=False reads it as it is")
    return io.BytesIO(data)


def load_variants(path, *, columns: list[str] | None = None, verify: bool = True):
    """The per-variant table of a dataset (parameters and summary metrics), all shards; ``columns``
    picks some (default: all); ``verify``: as :func:`load_dataset`."""
    import pandas as pd

    path = Path(path)
    manifest = _read_manifest(path)
    return pd.concat([pd.read_parquet(_shard_bytes(path, s, "variants", verify), columns=columns)
                      for s in manifest["shards"]], ignore_index=True)


def load_dataset(path, *, arrays: bool = False, verify: bool = True):
    """The strike table of a dataset folder: one row per strike, all shards, with the parameters.

    Args:
        path: Dataset folder written by :func:`run_sweep` (``warp-percussion sweep``).
        arrays: Also return the arrays: ``forces`` (strikes, window) float32, row s = strike row s,
            and, when written, the trajectories (``time``, ``variant`` and each key, variant-major)
            and ``audio`` (strikes, samples) float32, the sound clip of strike row s.
        verify: Check each file read against the sha256 its shard's marker records (one pass over
            bytes that are read anyway); False reads the files as they are.

    Returns:
        The strike table (pandas DataFrame), or ``(table, arrays)`` with ``arrays=True``.

    Raises:
        UserError: Not a finished dataset, or (``verify``) a shard file changed since it was written.
    """
    import pandas as pd

    path = Path(path)
    manifest = _read_manifest(path)
    if manifest["schema"]["strikes"] is None:
        raise UserError(f"{path}: written with outputs.strikes = false; it has no strike table")
    shards = manifest["shards"]
    table = pd.concat([pd.read_parquet(_shard_bytes(path, s, "strikes", verify)) for s in shards], ignore_index=True)
    if not arrays:
        return table
    out = {}
    for kind in ("forces", "audio"):
        if manifest["schema"].get(kind) is not None:
            out[kind] = _pad_concat([np.load(_shard_bytes(path, s, kind, verify)) for s in shards])
    if manifest["schema"]["trajectories"] is not None:
        parts = [np.load(_shard_bytes(path, s, "trajectories", verify)) for s in shards]
        out["time"] = parts[0]["time"]
        for key in parts[0].files:
            if key != "time":
                out[key] = np.concatenate([p[key] for p in parts])
    return table, out
