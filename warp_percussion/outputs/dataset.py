"""Synthetic strike datasets: a sweep's variants run in shards and written to a folder.

A dataset folder holds::

    manifest.json               scenario and sweep text, seeds, versions, variant count, shards, schema
    strikes-00000.parquet       one row per strike: the strike columns, then the variant's parameters
    variants-00000.parquet      one row per variant: its parameters, then its summary metrics
    trajectories-00000.npz      (outputs.trajectories) downsampled trajectories, float32, variant-major
    forces-00000.npy            (outputs.force_windows) per-strike normal force windows, float32
    audio-00000.npy             (outputs.strike_audio) per-strike sound clips, float32, unnormalised
    shard-00000.done            completion marker, written last

Shard ``k`` holds variants ``k·batch_size`` to ``(k+1)·batch_size − 1``. Every file appears whole
(temporary name, then ``os.replace``), and a shard counts as done only once its marker exists, so a
run killed at any point (even by SIGKILL) is finished by ``resume=True``, which runs the missing
shards only. Files are written deterministically (no timestamps inside), so a resumed run, a run
split differently across threads and a run on a Ray cluster give the same bytes, shard for shard.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write, json_default
from ..pipeline.build import batch_groups, scenario_character, scenario_drum, scenario_reference
from ..pipeline.run import run_scenarios
from ..pipeline.sweep import Sweep
from ..sim.strikes import STRIKE_COLUMNS
from .audiofiles import SIGNAL_UNITS, run_strike_clips

log = logging.getLogger("warp_percussion")

FORMAT = "warp-percussion-dataset"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
CPU_BATCH_BYTES = 256 * 2**20
"""Host memory one CPU batch's recording may take [bytes]; sizes the default batch."""
CUDA_BATCH_BYTES = 2 * 2**30
"""Device memory one CUDA batch's recording may take [bytes]."""


def shard_files(index: int) -> dict[str, str]:
    """File names of shard ``index`` by kind."""
    return {kind: f"{kind}-{index:05d}.{ext}" for kind, ext in (
        ("strikes", "parquet"), ("variants", "parquet"), ("trajectories", "npz"), ("forces", "npy"),
        ("audio", "npy"), ("shard", "done"))}


def default_batch_size(sweep: Sweep, device: str) -> int:
    """Variants per shard: as many as fit the recording into :data:`CPU_BATCH_BYTES` (or
    :data:`CUDA_BATCH_BYTES` on a GPU), at least 16 and at most 4096 (CPU) or 65536 (CUDA)."""
    s = sweep.base
    frames = int(s["sim.duration"] * s["sim.record_rate"]) + 1
    dof, hands = 16, 2  # sized for the largest preset, so the figure holds for any character
    floats = frames * (dof * (4 + 3 + 4) + hands * 3 * 4)
    cuda = str(device).startswith("cuda")
    budget, ceiling = (CUDA_BATCH_BYTES, 65536) if cuda else (CPU_BATCH_BYTES, 4096)
    size = budget // (floats * (4 if cuda else 12))  # float32 on the device; + float64 copy on the host
    return int(min(max(size, 16), ceiling, sweep.variant_count))


def build_manifest(sweep: Sweep, batch_size: int) -> dict:
    """The manifest of a dataset: everything that defines its content, no timestamps."""

    base = sweep.base
    shard_count = -(-sweep.variant_count // batch_size)
    outputs = base["outputs"]
    written = {"strikes": outputs["strikes"], "variants": True, "trajectories": outputs["trajectories"],
               "forces": outputs["force_windows"], "audio": outputs["strike_audio"]}
    kinds = [kind for kind, on in written.items() if on]
    parameters = {a.path: _dtype_name(a) for a in sweep.axes} | {"seed": "int64"}
    versions = {name: _version(name) for name in ("warp-percussion", "warp-lang", "numpy", "pandas", "pyarrow")}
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
            if outputs["strikes"] else None,
            "variants": {"columns": ["variant", *parameters, "<metrics of warp_percussion.pipeline.run.RunResult>"],
                         "parameters": parameters},
            "trajectories": {"doc": "npz: time (frames,) [s], variant (V,), and each trajectory of "
                                    "warp_percussion.pipeline.run.TRAJECTORY_KEYS as float32 (V, frames, ...)",
                             "rate": outputs["trajectory_rate"] or base["sim.record_rate"]}
            if outputs["trajectories"] else None,
            "forces": {"doc": "npy float32 (strikes, window): normal force [N] of each strike row from its "
                              "onset, at the run's force rate (variants-*.parquet: force_rate)"}
            if outputs["force_windows"] else None,
            "audio": {"doc": "npy float32 (strikes, samples): each strike row's sound alone on a head at rest, "
                             "from its onset (warp_percussion.sound.synthesis.run_strike_clips; rim shots silent), "
                             "unnormalised: " + SIGNAL_UNITS, "sample_rate": base["audio.sample_rate"],
                      "clip_duration": base["audio.clip_duration"]}
            if outputs["strike_audio"] else None,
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
) -> dict:
    """Run every variant of ``sweep`` and write the dataset folder ``out_dir``.

    Args:
        sweep: A loaded sweep (:func:`warp_percussion.pipeline.sweep.load_sweep`).
        out_dir: Dataset folder; must be new or empty unless ``resume``.
        batch_size: Variants per shard (default: the sweep's ``batch_size``, else sized to the device).
        resume: Finish the missing shards of an interrupted run of the same sweep.
        executor: ``"local"`` (this process) or ``"ray"`` (one task per shard on a Ray cluster).
        address: Ray cluster address (default: ``RAY_ADDRESS`` or a new local instance).
        device: Warp device (default: the scenario's ``sim.device``; Ray workers with a GPU use it).
        progress: Optional callback, ``progress(variants_done)`` after each shard (and once at the
            start with the variants already done by an earlier run).

    Returns:
        A summary: ``variant_count``, ``shard_count``, ``shards_run``, ``shards_skipped``,
        ``strike_count`` (of the shards run), ``wall_time_s``, ``out_dir``.
    """
    import time

    if executor not in ("local", "ray"):
        raise UserError(f"--executor: expected 'local' or 'ray', found {executor!r}")
    out = Path(out_dir)
    local_device = device or sweep.base["sim.device"]
    _preflight(sweep)
    manifest_path = out / MANIFEST
    old_manifest = None
    if batch_size is not None and batch_size < 1:
        raise UserError(f"--batch-size: expected an integer >= 1, found {batch_size}")
    if resume and manifest_path.is_file():
        old_manifest = json.loads(manifest_path.read_text())
        batch_size = batch_size or old_manifest.get("batch_size")
        _check_same_dataset(old_manifest, build_manifest(sweep, batch_size), out)
        manifest = old_manifest  # kept as the first run wrote it
    else:
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise UserError(f"{out}: exists and is not an empty folder; pass --resume to finish an interrupted "
                            "run of this sweep there, or choose a new folder")
        batch_size = batch_size or sweep.batch_size or default_batch_size(sweep, local_device)
        manifest = build_manifest(sweep, batch_size)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.tmp"):  # temporary files of a killed run
        stale.unlink()
    if manifest is not old_manifest:
        text = json.dumps(manifest, indent=2, sort_keys=True, default=json_default)
        atomic_write(manifest_path, lambda f: f.write(text.encode()))
    shards = manifest["shards"]
    todo = [s["index"] for s in shards if not _shard_done(out, s)]
    done_variants = sum(s["variants"][1] - s["variants"][0] for s in shards if s["index"] not in todo)
    if progress:
        progress(done_variants)
    start = time.perf_counter()
    strike_count = 0
    try:
        if executor == "local":
            results = (build_shard(sweep, k, batch_size, local_device) for k in todo)
        else:
            results = _ray_shards(sweep, todo, batch_size, address, device)
        for k, files in results:
            _write_shard(out, k, files)
            strike_count += files.pop("_strike_count")
            if progress:
                lo, hi = shards[k]["variants"]
                progress(hi - lo)
    except UserError:
        if created and len(todo) == len(shards) and not any(_shard_done(out, s) for s in shards):
            import shutil

            shutil.rmtree(out)  # nothing came of it: leave no folder behind
        raise
    return {"variant_count": sweep.variant_count, "shard_count": len(shards), "shards_run": len(todo),
            "shards_skipped": len(shards) - len(todo), "strike_count": strike_count,
            "wall_time_s": time.perf_counter() - start, "out_dir": str(out), "batch_size": batch_size}


def _preflight(sweep: Sweep) -> None:
    """Build variant 0 completely (character, drum, reference), so bad input stops the run before
    any file is written."""

    scenario = sweep.scenario(0)
    scenario_reference(scenario, scenario_character(scenario), scenario_drum(scenario))
    outputs = sweep.base["outputs"]
    if outputs["trajectories"] and any(a.path == "sim.duration" for a in sweep.axes):
        raise UserError(f"{sweep.source}: 'axes.sim.duration': trajectories need one time grid; set "
                        "\"outputs.trajectories\" = false in [set] to sweep the duration")


def _check_same_dataset(old: dict, new: dict, out: Path) -> None:
    """The inputs that define a dataset's content must match (the scenario's and the sweep's text, the
    seed, the sharding); defaults a newer package adds to the settings do not count."""
    def identity(manifest: dict) -> str:
        return json.dumps([manifest.get("format_version"), manifest["scenario"]["text"], manifest["sweep"]["text"],
                           manifest["sweep"]["seed"], manifest["variant_count"], manifest["batch_size"]])

    for key, same in (("scenario", old["scenario"]["text"] == new["scenario"]["text"]),
                      ("sweep", identity(old) == identity(new))):
        if not same:
            raise UserError(f"{out / MANIFEST}: {key!r} differs from this sweep's; --resume finishes the same "
                            "sweep only (same file, seed and batch size): choose a new folder")
    if old.get("versions") != new.get("versions"):
        log.warning("%s was started with other package versions (%s, now %s)", out, old.get("versions"),
                    new.get("versions"))


def _shard_done(out: Path, shard: dict) -> bool:
    return (out / shard_files(shard["index"])["shard"]).is_file() and all(
        (out / name).is_file() for name in shard["files"])


def _write_shard(out: Path, index: int, files: dict) -> None:
    names = shard_files(index)
    digests = {}
    for kind in ("strikes", "variants", "trajectories", "forces", "audio"):
        if kind in files:
            atomic_write(out / names[kind], lambda f, data=files[kind]: f.write(data))
            digests[names[kind]] = hashlib.sha256(files[kind]).hexdigest()
    marker = json.dumps({"files": digests}, indent=1, sort_keys=True).encode()
    atomic_write(out / names["shard"], lambda f: f.write(marker))


def build_shard(sweep: Sweep, index: int, batch_size: int, device: str) -> tuple[int, dict]:
    """Run shard ``index`` and serialise it: ``(index, {kind: bytes, "_strike_count": n})``.

    Variants that can share a kernel (:func:`warp_percussion.pipeline.run.batch_groups`) run as one batch
    each; the tables come out ordered by variant index.
    """
    import pandas as pd


    lo, hi = index * batch_size, min((index + 1) * batch_size, sweep.variant_count)
    params = [sweep.variant(i) for i in range(lo, hi)]
    scenarios = [sweep.base.with_overrides(p) for p in params]
    outputs = sweep.base["outputs"]
    strikes, forces, variants, trajectories, clips = [], [], [], [], []
    for members in batch_groups(scenarios):
        result = run_scenarios([scenarios[i] for i in members], device=device)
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
        if outputs["trajectories"]:
            trajectories.append((global_index, _downsample(result, outputs["trajectory_rate"])))
        if outputs["strike_audio"]:
            clips.append(run_strike_clips(result))
    variants_table = pd.concat(variants, ignore_index=True)
    order = np.argsort(variants_table["variant"].to_numpy(), kind="stable")
    files = {"variants": _parquet_bytes(_typed(variants_table.iloc[order], sweep))}
    strike_table = pd.concat(strikes, ignore_index=True)
    strike_order = np.argsort(strike_table["variant"].to_numpy(), kind="stable")
    if outputs["strikes"]:
        files["strikes"] = _parquet_bytes(_typed(strike_table.iloc[strike_order], sweep))
    if outputs["force_windows"]:
        files["forces"] = _npy_bytes(_pad_concat(forces)[strike_order])
    if outputs["trajectories"]:
        files["trajectories"] = _npz_bytes(_merge_trajectories(trajectories, sweep))
    if outputs["strike_audio"]:
        files["audio"] = _npy_bytes(_pad_concat(clips)[strike_order])
    files["_strike_count"] = len(strike_table)
    return index, files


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


def _parquet_bytes(table) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    buffer = io.BytesIO()
    pq.write_table(pa.Table.from_pandas(table, preserve_index=False), buffer, compression="zstd")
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
    try:
        import ray
    except ModuleNotFoundError:
        raise UserError("--executor ray needs Ray: pip install 'warp-percussion[ray]'") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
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
    finally:
        if started:
            ray.shutdown()


def _ray_build_shard(sweep: Sweep, index: int, batch_size: int, device: str | None):
    """A Ray task: one shard on this worker's device (its GPU if Ray gave it one, else the CPU)."""
    import warp as wp

    wp.config.quiet = True
    if device is None:
        import ray

        device = "cuda:0" if ray.get_gpu_ids() else "cpu"
    return build_shard(sweep, index, batch_size, device)


def _read_manifest(path: Path) -> dict:
    manifest_path = path / MANIFEST
    if not manifest_path.is_file():
        raise UserError(f"{path}: not a dataset folder (no {MANIFEST})")
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("format") != FORMAT:
        raise UserError(f"{manifest_path}: not a {FORMAT} manifest")
    missing = [s["index"] for s in manifest["shards"] if not _shard_done(path, s)]
    if missing:
        raise UserError(f"{path}: {len(missing)} of {len(manifest['shards'])} shards are missing (first: {missing[0]});"
                        " finish the run with `warp-percussion sweep ... --resume`")
    return manifest


def load_variants(path, columns: list[str] | None = None):
    """The per-variant table of a dataset (parameters and summary metrics), all shards; ``columns``
    picks some (default: all)."""
    import pandas as pd

    path = Path(path)
    manifest = _read_manifest(path)
    return pd.concat([pd.read_parquet(path / shard_files(s["index"])["variants"], columns=columns)
                      for s in manifest["shards"]], ignore_index=True)


def load_dataset(path, arrays: bool = False):
    """The strike table of a dataset folder: one row per strike, all shards, with the parameters.

    Args:
        path: Dataset folder written by :func:`run_sweep` (``warp-percussion sweep``).
        arrays: Also return the arrays: ``forces`` (strikes, window) float32, row s = strike row s,
            and, when written, the trajectories (``time``, ``variant`` and each key, variant-major)
            and ``audio`` (strikes, samples) float32, the sound clip of strike row s.

    Returns:
        The strike table (pandas DataFrame), or ``(table, arrays)`` with ``arrays=True``.
    """
    import pandas as pd

    path = Path(path)
    manifest = _read_manifest(path)
    if manifest["schema"]["strikes"] is None:
        raise UserError(f"{path}: written with outputs.strikes = false; it has no strike table")
    shards = manifest["shards"]
    table = pd.concat([pd.read_parquet(path / shard_files(s["index"])["strikes"]) for s in shards],
                      ignore_index=True)
    if not arrays:
        return table
    out = {}
    for kind in ("forces", "audio"):
        if manifest["schema"].get(kind) is not None:
            out[kind] = _pad_concat([np.load(path / shard_files(s["index"])[kind]) for s in shards])
    if manifest["schema"]["trajectories"] is not None:
        parts = [np.load(path / shard_files(s["index"])["trajectories"]) for s in shards]
        out["time"] = parts[0]["time"]
        for key in parts[0].files:
            if key != "time":
                out[key] = np.concatenate([p[key] for p in parts])
    return table, out
