"""Strike datasets: a sweep of a few hundred variants writes one strike row per event with its
variant's parameters; a run killed by SIGKILL and resumed, and a run on a local Ray instance, equal
the uninterrupted run byte for byte."""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from warp_percussion import load_dataset
from warp_percussion.cli.main import main
from warp_percussion.core.files import LOCK_NAME
from warp_percussion.outputs.dataset import CPU_BATCH_BYTES, default_batch_size, load_variants, run_sweep
from warp_percussion.pipeline.sweep import load_sweep

FORCE_RTOL = 1e-5
"""Peak force of a strike row against the maximum of its float32 force window."""

SWEEP = """[sweep]
scenario = "basic-stroke"
method = "random"
samples = {samples}
seed = 11

[set]
"sim.duration" = 0.6
"drum.center" = [0.66, 0.03, 1.25]     # 9 mm under the stroke's lowest point (its start): one strike at 0.48 s
"outputs.trajectory_rate" = 50.0

[axes]
"control.ik_gain" = {{ low = 0.6, high = 1.0 }}
"drum.params.head_stiffness" = {{ low = 5e4, high = 5e5, log = true }}
"control.mode" = {{ choices = ["joint", "hybrid"] }}
"""


def _write_sweep(folder, samples):
    path = folder / f"sweep-{samples}.toml"
    path.write_text(SWEEP.format(samples=samples))
    return path


def _files(folder):
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def big(tmp_path_factory):
    """240 variants in 4 shards (both modes, so each shard runs as two batches)."""
    folder = tmp_path_factory.mktemp("big")
    sweep = load_sweep(_write_sweep(folder, 240))
    summary = run_sweep(sweep, folder / "data", batch_size=64)
    return sweep, folder / "data", summary


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """48 variants in 6 shards of 8, run without interruption: the reference for resume and Ray."""
    folder = tmp_path_factory.mktemp("small")
    path = _write_sweep(folder, 48)
    run_sweep(load_sweep(path), folder / "data", batch_size=8)
    return path, folder / "data"


def test_strike_table_has_one_row_per_strike_with_its_variants_parameters(big):
    """Every variant's strikes are rows carrying that variant's parameters; counts match the per-variant table."""
    sweep, data, summary = big
    table, arrays = load_dataset(data, arrays=True)
    variants = load_variants(data)
    assert summary["shard_count"] == 4 and len(variants) == 240
    assert variants["variant"].tolist() == list(range(240))
    assert len(table) == summary["strike_count"] == variants["strike_count"].sum()
    assert (variants["strike_count"] >= 1).all()
    counts = np.bincount(table["variant"], minlength=240)
    assert np.array_equal(counts, variants["strike_count"].to_numpy())
    for name in sweep.parameter_names:
        expected = [sweep.variant(v)[name] for v in table["variant"]]
        assert table[name].tolist() == expected
        assert variants[name].tolist() == [sweep.variant(v)[name] for v in range(240)]
    assert set(table["control.mode"]) == {"joint", "hybrid"}
    assert table["variant"].is_monotonic_increasing
    # the arrays line up with the rows: a row's peak force is the maximum of its force window
    assert arrays["forces"].shape[0] == len(table)
    assert np.allclose(arrays["forces"].max(axis=1), table["peak_force"], rtol=FORCE_RTOL)
    # every strike is a real one (no run starts in contact): it hits the head moving toward it
    assert (table["time"] > 0.2).all() and (table["velocity"] > 0.3).all() and (table["surface"] == "head").all()
    assert arrays["q"].shape == (240, 31, 8) and np.allclose(arrays["time"], np.arange(31) * 0.02)
    assert arrays["q"].dtype == np.float32 and arrays["variant"].tolist() == list(range(240))


def test_a_sweep_killed_by_sigkill_and_resumed_equals_the_uninterrupted_one(small, tmp_path):
    """SIGKILL after the first shard's marker, then --resume: every file equals the uninterrupted run's bytes."""
    path, reference = small
    out = tmp_path / "data"
    proc = subprocess.Popen([sys.executable, "-m", "warp_percussion.cli", "--quiet", "sweep", str(path), "--out",
                             str(out), "--batch-size", "8"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (out / "shards" / "part-00000.done").exists():
        assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before its first shard"
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(p.name for p in out.glob("shards/*.done"))
    assert 1 <= len(done) < 6, done
    assert main(["--quiet", "sweep", str(path), "--out", str(out), "--resume"]) == 0
    assert _files(out) == _files(reference)


KILL_INSIDE_WRITE = """
import os, signal, sys
from pathlib import Path
from warp_percussion.core import files
from warp_percussion.cli import main

target, write_whole = sys.argv[1], files.atomic_write_path


def killed_halfway(path, write):
    # the writer is killed with half of the target's bytes in its temporary file
    if "/".join(Path(path).parts[-2:]) != target:
        return write_whole(path, write)
    tmp = files.temporary_sibling(path)
    write(str(tmp))
    os.truncate(tmp, os.path.getsize(tmp) // 2)
    os.kill(os.getpid(), signal.SIGKILL)


files.atomic_write_path = killed_halfway
sys.exit(main(sys.argv[2:]))
"""
"""A sweep whose process kills itself (SIGKILL) inside the atomic write of the file named by its
first argument (relative to the dataset folder), with half of the bytes in the temporary file."""


@pytest.mark.parametrize("target", ["trajectories/part-00002.npz", "shards/part-00002.done"])
def test_a_sweep_killed_inside_a_write_and_resumed_equals_the_uninterrupted_one(small, tmp_path, target):
    """SIGKILL with a shard's data file (or its marker) half-written under its temporary name:
    the final name never appears, the shard is not counted done, and --resume removes the partial
    file and writes every file with the uninterrupted run's bytes."""
    path, reference = small
    out = tmp_path / "data"
    proc = subprocess.run([sys.executable, "-c", KILL_INSIDE_WRITE, target, "--quiet", "sweep", str(path), "--out",
                           str(out), "--batch-size", "8"], capture_output=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    partial = [p.relative_to(out) for p in out.rglob(".*") if p.is_file() and p.name != LOCK_NAME]
    assert len(partial) == 1 and partial[0].parent == Path(target).parent, partial
    assert partial[0].name.startswith(f".{Path(target).stem}.")
    assert not (out / target).exists() and not (out / "shards" / "part-00002.done").exists()
    assert (out / "shards" / "part-00001.done").exists()
    assert main(["--quiet", "sweep", str(path), "--out", str(out), "--resume"]) == 0
    assert _files(out) == _files(reference)


def test_a_sweep_on_a_local_ray_instance_equals_the_local_run(small, tmp_path):
    """--executor ray (two worker processes on loopback) writes the same bytes as the local executor."""
    import ray

    path, reference = small
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        summary = run_sweep(load_sweep(path), tmp_path / "data", batch_size=8, executor="ray")
    finally:
        ray.shutdown()
    assert summary["shards_run"] == 6
    assert _files(tmp_path / "data") == _files(reference)


def test_each_table_folder_opens_directly_in_pandas_pyarrow_polars_and_duckdb(big):
    """strikes/ and variants/ are plain Parquet datasets: four readers give load_dataset's rows (every column; floats to rounding), and the
    schema carries each column's unit and each parameter's scenario key."""
    import duckdb
    import pandas as pd
    import polars as pl
    import pyarrow.dataset as ds

    sweep, data, _ = big
    table, variants = load_dataset(data), load_variants(data)
    for folder, expected in (("strikes", table), ("variants", variants)):
        path = data / folder
        frames = {
            "pandas": pd.read_parquet(path),
            "pyarrow": ds.dataset(path, format="parquet").to_table().to_pandas(),
            "polars": pl.read_parquet(path).to_pandas(),
            "duckdb": duckdb.sql(f"select * from '{path}/*.parquet'").df(),
        }
        for reader, frame in frames.items():
            frame = frame.sort_values("variant", kind="stable").reset_index(drop=True)
            assert list(frame.columns) == list(expected.columns), reader
            assert np.array_equal(frame["variant"], expected["variant"]), reader
            numeric = [c for c in expected.columns if expected[c].dtype.kind == "f"]
            assert np.allclose(frame[numeric].to_numpy(float), expected[numeric].to_numpy(float), equal_nan=True), reader
            for column in (c for c in expected.columns if c not in numeric):  # integers, flags, names
                assert frame[column].tolist() == expected[column].tolist(), (reader, column)
    schema = ds.dataset(data / "strikes", format="parquet").schema
    meta = {f.name: {k.decode(): v.decode() for k, v in (f.metadata or {}).items()} for f in schema}
    assert meta["velocity"] == {"unit": "m/s"} and meta["time_error"] == {"unit": "s"}
    assert meta["control.ik_gain"] == {"scenario_key": "control.ik_gain"}
    assert meta["seed"] == {"scenario_key": "seed"} and meta["variant"] == {}
    assert ds.dataset(data / "variants", format="parquet").schema.field("tip_rms_error").metadata == {b"unit": b"m"}


def test_resume_recovers_a_run_killed_while_writing_its_manifest_and_reruns_damaged_shards(small, tmp_path, caplog):
    """A folder holding only a killed run's temporaries (a half-written manifest, a shard's temporary)
    resumes from the start; then a bit-flipped and a truncated shard are found by their sha256, said
    so, and run again; both times the folder ends byte-identical to the uninterrupted run."""
    path, reference = small
    out = tmp_path / "data"
    (out / "strikes").mkdir(parents=True)
    (out / ".manifest.0123456789ab.json").write_text('{"format": "warp-perc')
    (out / "strikes" / ".part-00000.0123456789ab.parquet").write_bytes(b"PAR1")
    assert main(["--quiet", "sweep", str(path), "--out", str(out), "--resume", "--batch-size", "8"]) == 0
    assert _files(out) == _files(reference)
    flipped = bytearray((out / "strikes" / "part-00002.parquet").read_bytes())
    flipped[len(flipped) // 2] ^= 0x10
    (out / "strikes" / "part-00002.parquet").write_bytes(bytes(flipped))
    (out / "variants" / "part-00004.parquet").write_bytes((out / "variants" / "part-00004.parquet").read_bytes()[:64])
    summary = run_sweep(load_sweep(path), out, resume=True)
    assert (summary["shards_run"], summary["shards_repaired"]) == (2, 2)
    assert "shard 2: strikes/part-00002.parquet does not match the sha256" in caplog.text
    assert "shard 4: variants/part-00004.parquet does not match the sha256" in caplog.text
    assert _files(out) == _files(reference)


def test_two_sweeps_started_together_on_one_new_folder_leave_one_sweeps_dataset(tmp_path):
    """Two processes start the same folder at once: one writes it (exit 0), the other is refused with
    exit 2 (the folder is locked, or already holds the first one's files), and the dataset loads whole."""
    out = tmp_path / "data"
    sweeps = [_write_sweep(tmp_path, samples) for samples in (8, 12)]
    procs = [subprocess.Popen([sys.executable, "-m", "warp_percussion.cli", "--quiet", "sweep", str(path), "--out",
                               str(out), "--batch-size", "4"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for path in sweeps]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert sorted(code for code, _ in results) == [0, 2], results
    winner = [code for code, _ in results].index(0)
    refusal = results[1 - winner][1].strip()
    assert "in use by another sweep (pid " in refusal or "exists and is not empty" in refusal, refusal
    assert len(load_variants(out)) == (8, 12)[winner]
    assert sorted(p.name for p in (out / "shards").iterdir()) == [f"part-{k:05d}.done" for k in range(2 + winner)]


GESTURES = """[sweep]
scenario = "french-legato"
method = "random"
samples = 12
seed = 5

[set]
"sim.duration" = 0.8
"performer.strokes" = 1
"performer.lead_in" = 0.3
"outputs.trajectories" = false

[axes]
"performer.dynamics" = { choices = ["p", "mf", "f"] }
"performer.tempo" = { low = 90.0, high = 140.0 }
"character.stature" = { low = 1.66, high = 1.80 }
"""


def test_own_gestures_in_one_shard_report_each_stage_and_equal_a_sharded_run(tmp_path):
    """Each variant its own performer gesture (one batched IK per batch): a one-shard run moves the
    progress per stage (references, steps, written) and reports every stage's time, and its strike
    table and force windows equal those of the same sweep run in three shards."""
    path = tmp_path / "gestures.toml"
    path.write_text(GESTURES)
    sweep = load_sweep(path)
    reports, stages = [], {}
    run_sweep(sweep, tmp_path / "one", batch_size=12, progress=reports.append,
              stages=lambda name, seconds: stages.setdefault(name, []).append(seconds))
    run_sweep(sweep, tmp_path / "three", batch_size=4)
    assert reports[0] == 0 and len(reports) >= 4  # the variants done before, then several moves
    assert np.cumsum(reports[1:])[0] == pytest.approx(12 / 3)  # the references of the one batch
    assert sum(reports) == pytest.approx(12)
    assert set(stages) == {"references", "model", "simulation", "results", "writing"}
    assert all(s >= 0 for seconds in stages.values() for s in seconds)
    one, one_arrays = load_dataset(tmp_path / "one", arrays=True)
    three, three_arrays = load_dataset(tmp_path / "three", arrays=True)
    assert len(one) >= 12 and one.equals(three)
    assert np.array_equal(one_arrays["forces"], three_arrays["forces"])


def test_a_variant_out_of_reach_is_flagged_and_the_sweep_carries_on(tmp_path, caplog):
    """A sweep whose second performer (1.0 m tall, the drum placed for an adult) cannot reach the drum: the sweep
    finishes, the variant is named in a warning and flagged in ``reach_error`` (over 10 cm off), and the adult
    variant beside it is untouched (within 1 mm of its path, every stroke struck); the same performer in a single
    run is refused with exit status 2, naming the reach."""
    (tmp_path / "reach.toml").write_text(
        '[sweep]\nscenario = "french-legato"\nmethod = "grid"\n[set]\n"sim.duration" = 1.0\n'
        '"performer.strokes" = 2\n[axes]\n"performer.stature" = [1.74, 1.0]\n')
    run_sweep(load_sweep(tmp_path / "reach.toml"), tmp_path / "out")
    variants = load_variants(tmp_path / "out").set_index("variant")
    assert variants.loc[0, "reach_error"] < 1e-3 and variants.loc[1, "reach_error"] > 0.1
    assert variants.loc[0, "missed_strikes"] == 0 and variants.loc[0, "strike_count"] == 2
    assert "variant(s) 1: the gesture is out of the body's reach" in caplog.text
    assert main(["--quiet", "run", "french-legato", "-o", "performer.stature=1.0", "-o", "variants=1"]) == 2


def test_a_rehearsed_sweep_plans_its_batches_for_a_reference_per_variant():
    """A sweep whose variants rehearse (hybrid mode, control.rehearsals > 0) holds one reference per variant, so
    its default batch is smaller than the same sweep's without rehearsal, and both fit CPU_BATCH_BYTES at the
    12 bytes a float (float32 on the device, float64 on the host) they are planned for."""
    sweep = load_sweep("gains")
    sizes = {}
    for rehearsals in (0, 3):
        base = sweep.base.with_overrides({"control.mode": "hybrid", "control.rehearsals": rehearsals,
                                          "sim.duration": 9.0})
        sizes[rehearsals] = default_batch_size(dataclasses.replace(sweep, base=base, variant_count=10**6), "cpu")
    assert 16 <= sizes[3] < sizes[0]
    recording = (9 * sweep.base.sim.record_rate + 1) * (16 * 11 + 2 * 3 * 4)  # a variant's floats (16 DOF, 2 hands)
    reference = (9 * 1000 + 1) * (16 + 3 * 2)  # its own reference, planned at 1 kHz
    assert sizes[3] * (recording + reference) * 12 <= CPU_BATCH_BYTES < (sizes[3] + 1) * (recording + reference) * 12
