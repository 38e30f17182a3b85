"""Every command against hostile input, as one table: binary, non-UTF-8, empty, truncated, foreign,
wrong-type, out-of-range and huge values, plain files where folders belong, a full or read-only
disk, a second writer. Each case must exit with status 2 and one line that names the file or option,
print no traceback and leave the working folder exactly as it was. The cases run in-process through
``main()`` and fail before any kernel is launched (the run folders they read are saved once from
the shared ``struck_run``); a property test throws arbitrary values at every numeric scenario key."""

import errno
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import warp as wp
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import warp_percussion.core.files
import warp_percussion.pipeline.run
from warp_percussion.cli.main import main
from warp_percussion.core.errors import UserError
from warp_percussion.core.files import atomic_folder, exclusive_lock
from warp_percussion.pipeline.run import memory_estimate
from warp_percussion.pipeline.scenario import SCHEMA, Field, load_scenario, lookup_field

SWEEP = """[sweep]
scenario = "basic-stroke"
method = "{method}"
{samples}
[set]
"sim.duration" = 0.3
[axes]
{axes}
"""
SMALL_AXES = '"control.ik_gain" = [0.8, 1.0]'
BVH_NO_FRAMES = """HIERARCHY
ROOT hips
{
 OFFSET 0 0 0
 CHANNELS 3 Xposition Yposition Zposition
 End Site
 {
  OFFSET 0 10 0
 }
}
MOTION
Frames: 0
Frame Time: 0.01
"""


def _write_sweep(path, method="grid", samples="", axes=SMALL_AXES, extra=""):
    path.write_text(SWEEP.format(method=method, samples=samples, axes=axes).replace("[set]\n", "[set]\n" + extra))
    return path


@pytest.fixture(scope="module")
def work(tmp_path_factory, struck_run):
    """A folder of damaged inputs beside one good run folder (``run``), the cwd of every case."""
    w = tmp_path_factory.mktemp("hostile")
    (w / "binary.toml").write_bytes(b"\x00\x01\x02\xff\xfe" * 50)
    (w / "latin1.toml").write_bytes(b'name = "caf\xe9"\n')
    (w / "binary.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00" * 20)
    (w / "latin1.bvh").write_bytes(b"HIERARCHY\nROOT h\xe9\n")
    (w / "no-frames.bvh").write_text(BVH_NO_FRAMES)
    (w / "plain-file").write_text("not a folder\n")
    (w / "other").mkdir()
    (w / "other" / "notes.txt").write_text("keep me\n")
    (w / "empty.npz").write_bytes(b"")
    (w / "truncated.npz").write_bytes(b"PK\x03\x04" + b"\x00" * 20)
    for name, reference in (("empty-ref.toml", "empty.npz"), ("truncated-ref.toml", "truncated.npz")):
        (w / name).write_text(f'[reference]\nkind = "file"\nfile = "{reference}"\n')
    struck_run.save(w / "run")
    damaged = {
        "short-metrics": lambda d: _edit_summary(d, lambda s: s["metrics"].update(tip_rms_error=[0.1])),
        "no-metrics": lambda d: _edit_summary(d, lambda s: s["metrics"].pop("tip_max_error")),
        "text-metrics": lambda d: _edit_summary(d, lambda s: s["metrics"].update(diverged=["no", "no"])),
        "binary-summary": lambda d: (d / "summary.json").write_bytes(b"\xff\xd8\xff\xe0" * 10),
        "foreign-summary": lambda d: (d / "summary.json").write_text("[1, 2, 3]"),
        "truncated-npz": lambda d: (d / "trajectories.npz").write_bytes((d / "trajectories.npz").read_bytes()[:300]),
        "empty-npz": lambda d: (d / "trajectories.npz").write_bytes(b""),
        "empty-forces": lambda d: (d / "strike_forces.npy").write_bytes(b""),
        "nan-strike": lambda d: _edit_strikes(d, lambda s: s.loc.__setitem__((1, "time"), np.nan)),
        "negative-duration": lambda d: _edit_strikes(d, lambda s: s.__setitem__("duration", -s["duration"])),
        "late-strike": lambda d: _edit_strikes(d, lambda s: s.__setitem__("time", s["time"] + 5.0)),
        "third-hand": lambda d: _edit_strikes(d, lambda s: s.__setitem__("hand", s["hand"] + 1)),
        "short-time": lambda d: _edit_trajectories(d, lambda z: z.update(time=z["time"][:-1])),
        "backward-time": lambda d: _edit_trajectories(d, lambda z: z["time"].__setitem__(5, 0.0)),
        "nan-tip": lambda d: _edit_trajectories(d, lambda z: z["tip"].__setitem__((1, 7, 0, 2), np.nan)),
        "three-quaternion": lambda d: _edit_trajectories(d, lambda z: z.update(body_rot=z["body_rot"][..., :3])),
        "nan-forces": lambda d: np.save(d / "strike_forces.npy", np.full_like(np.load(d / "strike_forces.npy"), np.inf)),
    }
    for name, damage in damaged.items():
        shutil.copytree(w / "run", w / name)
        damage(w / name)
    _write_sweep(w / "good.toml")
    _write_sweep(w / "latin-huge.toml", method="latin", samples="samples = 1000000000",
                 axes='"control.ik_gain" = { low = 0.5, high = 1.5 }')
    _write_sweep(w / "grid-huge.toml", axes='"control.ik_gain" = { low = 0.5, high = 1.5, count = 100000 }\n'
                 '"control.ik_damping" = { low = 0.01, high = 0.1, count = 100000 }')
    (w / "a.c3d").mkdir()
    (w / "pickled.npz").write_bytes(b"\x80\x04\x95" + b"\x00" * 40)
    (w / "motive-rate-0.csv").write_text("Format Version,1.23,Capture Frame Rate,240,Export Frame Rate,0,Length Units,"
                                         "Meters,Rotation Type,Quaternion\n")
    _write_sweep(w / "reference-rate.toml", axes='"reference.rate" = [250.0, 1e300]')
    _write_sweep(w / "late-bad.toml", axes='"drum.modes" = [4, 50]', extra='"drum.preset" = "timpano"\n')
    (w / "foreign-dataset").mkdir()
    (w / "foreign-dataset" / "manifest.json").write_text('{"format": "something-else"}')
    (w / "truncated-dataset").mkdir()
    (w / "truncated-dataset" / "manifest.json").write_text('{"format": "warp-percussion-data')
    return w


def _edit_summary(folder, change):
    summary = json.loads((folder / "summary.json").read_text())
    change(summary)
    (folder / "summary.json").write_text(json.dumps(summary))


def _edit_trajectories(folder, change):
    arrays = dict(np.load(folder / "trajectories.npz"))
    change(arrays)
    np.savez_compressed(folder / "trajectories.npz", **arrays)


def _edit_strikes(folder, change):
    import pandas as pd

    strikes = pd.read_parquet(folder / "strikes.parquet")
    change(strikes)
    strikes.to_parquet(folder / "strikes.parquet", index=False)


GPU = wp.get_cuda_device_count()
MISSING_GPU = f"cuda:{GPU}"

CASES = [
    # scenario files and values (run)
    ("run binary.toml", "binary.toml: expected a scenario file (TOML) in UTF-8, found binary data"),
    ("run latin1.toml", "latin1.toml:1: expected a scenario file (TOML) in UTF-8, found byte 0xe9"),
    ("run empty-ref.toml", "is not a warp-percussion reference"),
    ("run truncated-ref.toml", "is not a warp-percussion reference"),
    ("run basic-stroke -o character.stature=1e300", "'character.stature': expected a value <= 3.0"),
    ("run basic-stroke -o character.body_mass=1e300", "'character.body_mass': expected a value <= 650"),
    ("run basic-stroke -o sim.duration=1e300", "driven by variants, sim.duration, sim.record_rate"),
    ("run basic-stroke -o variants=100000000", "over the limit of"),
    ("run basic-stroke -o reference.rate=1e308", "driven by variants, sim.duration, sim.record_rate, reference.rate"),
    ("run basic-stroke -o reference.duration=1e308", "sim.record_rate, reference.rate, reference.duration: lower"),
    ("run french-legato -o reference.rate=1e6 --max-memory 1G", "(building references 3.41 GiB, references 873 MiB)"),
    ("sweep reference-rate.toml --out d", "driven by sweep.batch_size (--batch-size), variants, sim.duration, "
     "sim.record_rate, reference.rate"),
    ("run basic-stroke -o sim.strike_capacity=1000000000", "'sim.strike_capacity': expected a value <= 1000000"),
    ("run basic-stroke -o sim.record_rate=0.001", "'sim.record_rate': expected a value >= 10"),
    ("run basic-stroke -o sim.dt=inf", "'sim.dt': expected a finite number"),
    ("run basic-stroke -o sim.device=tpu:7", "'sim.device': expected cpu, cuda or cuda:N, found 'tpu:7'"),
    ("run basic-stroke --device tpu:7", "argument --device: expected cpu, cuda or cuda:N, found 'tpu:7'"),
    (f"run basic-stroke --device {MISSING_GPU}", f"--device: '{MISSING_GPU}' does not exist"),
    ("run basic-stroke --seed -1", "argument --seed: expected an integer >= 0"),
    ("run basic-stroke --seed abc", "argument --seed: expected an integer"),
    ("run basic-stroke --out plain-file", "--out 'plain-file': expected a folder, found a file"),
    ("run basic-stroke --out other", "--out 'other': a folder of other files (no summary.json)"),
    ("run basic-stroke --out .", "--out '.': the current folder (or one above it) cannot be replaced"),
    ("run basic-stroke --max-memory 1K", "over the limit of 1 KiB"),
    ("run basic-stroke --max-memory lots", "argument --max-memory: expected a size such as 4G"),
    # schema and export-model
    ("schema --out no-such-folder/schema.json", "no-such-folder/schema.json: cannot write here"),
    ("schema --out run", "run: expected a file name, found a folder"),
    ("export-model --param stature=1e300", "'stature' must be at most 3"),
    ("export-model --param stature=abc", "'stature' must be a positive number"),
    ("export-model --out no-such-folder/a.xml", "no-such-folder/a.xml: cannot write here"),
    # import-mocap
    ("import-mocap binary.csv --units mm --tip T --out r.npz", "binary.csv: expected a CSV file in UTF-8, found binary"),
    ("import-mocap latin1.bvh --units cm --tip h --out r.npz", "latin1.bvh:2: expected a BVH file in UTF-8"),
    ("import-mocap no-frames.bvh --units cm --tip hips --out r.npz", "'Frames:': expected at least one frame"),
    ("import-mocap x.csv --units mm --tip T --out r.npz --cutoff abc", "argument --cutoff: expected a finite number"
     " > 0 (as the scenario's mocap.cutoff) or 'none', found 'abc'"),
    ("import-mocap x.csv --units mm --tip T --out r.npz --scale 0", "argument --scale: expected a finite number > 0"),
    ("import-mocap x.csv --units mm --tip T --out r.npz --max-gap -1", "argument --max-gap: expected an integer >= 0"),
    ("import-mocap x.csv --units mm --tip T --out r.npz --rate inf", "argument --rate: expected a finite number"),
    ("import-mocap binary.csv --units mm --tip T --out r.npz --tip-offset abc", "--tip-offset: expected 1 "
     "comma-separated finite numbers, got 'abc'"),
    ("import-mocap binary.csv --units mm --tip T --out r.npz --tip-offset nan", "--tip-offset: expected 1"),
    ("import-mocap binary.csv --units mm --tip T --out r.npz --head-normal 0,0,0", "--head-normal: expected a "
     "non-zero direction"),
    ("import-mocap binary.csv --units mm --tip T --out r.npz --option bogus=1", "--option bogus=...: unknown import "
     "option"),
    ("import-mocap a.c3d --tip T --out r.npz", "capture file 'a.c3d': expected a capture file, found a folder"),
    ("import-mocap motive-rate-0.csv --tip T --out r.npz", "motive-rate-0.csv: line 1: 'Export Frame Rate' is '0'; "
     "expected a rate > 0 Hz"),
    ("run basic-stroke -o reference.kind=file -o reference.file=pickled.npz", "reference file '{work}/pickled.npz' is "
     "not a warp-percussion reference: expected a .npz (zip) archive, found a file starting with b'\\x80\\x04"),
    ("run basic-stroke -o reference.kind=file -o reference.file=other", "override 'reference.file': expected an "
     "existing file, found '{work}/other'"),
    # bench
    ("bench --threads 0", "argument --threads: expected an integer >= 1"),
    ("bench --threads -2", "argument --threads: expected an integer >= 1"),
    ("bench --dt 0.1", "argument --dt: expected a finite number >= 1e-06 and <= 0.01 (as the scenario's sim.dt)"),
    ("bench --dt inf", "argument --dt: expected a finite number"),
    ("bench --variants 0", "argument --variants: expected an integer >= 1"),
    ("bench --variants 100000000", "bench: would need about"),
    ("bench --steps 1000000000", "driven by --variants, --steps"),
    (f"bench --device {MISSING_GPU}", "does not exist"),
    # run folders (audio, render, export-usd, report)
    ("audio plain-file --out a", "RUN_DIR 'plain-file': expected a run folder"),
    ("audio no-such-run --out a", "run folder 'no-such-run' does not exist"),
    ("audio short-metrics --out a", "'metrics.tip_rms_error': expected 2 number(s), one per variant"),
    ("audio no-metrics --out a", "'metrics' lacks tip_max_error"),
    ("audio text-metrics --out a", "'metrics.diverged': expected 2 number(s)"),
    ("audio binary-summary --out a", "summary.json:1: expected a JSON file in UTF-8, found byte 0xff"),
    ("audio foreign-summary --out a", "summary.json: expected a JSON object, found list"),
    ("audio truncated-npz --out a", "trajectories.npz: not a readable .npz file"),
    ("audio empty-npz --out a", "trajectories.npz: not a readable .npz file"),
    ("audio empty-forces --out a", "strike_forces.npy: not a readable .npy file"),
    ("export-usd nan-strike --out s.usda", "nan-strike/strikes.parquet: column 'time' holds nan at row 1; expected "
     "finite numbers"),
    ("render negative-duration --out f.png", "negative-duration/strikes.parquet: column 'duration' holds -0.0"),
    ("report late-strike", "at row 0; expected an onset inside the run, 0-1 s (sim.duration in summary.json)"),
    ("audio third-hand --out a", "third-hand/strikes.parquet: column 'hand' holds 1 at row 0; expected a hand index"),
    ("export-usd short-time --out s.usda", "short-time/trajectories.npz: 'q' has shape (2, 251, 8), expected (2, 250, "
     "dofs) for 2 variant(s) and the 250 frame(s) of 'time'"),
    ("render backward-time --out f.png", "backward-time/trajectories.npz: 'time' does not increase at frame 5"),
    ("report nan-tip", "nan-tip/trajectories.npz: 'tip': NaN or infinite values at variant 1 (which did not diverge)"),
    ("export-usd three-quaternion --out s.usda", "three-quaternion/trajectories.npz: 'body_rot' has shape (2, 251, 8, "
     "3), expected (2, 251, bodies, 4)"),
    ("audio nan-forces --out a", "nan-forces/strike_forces.npy: force windows: NaN or infinite values at row 0"),
    ("audio run --out a --rate 0", "argument --rate: expected an integer >= 8000 and <= 384000"),
    ("audio run --out a --tail -1", "argument --tail: expected a finite number >= 0"),
    ("audio run --out a --tail 1e9", "audio: would need about"),
    ("audio run --out a --modes 100000", "argument --modes: expected an integer >= 1 and <= 200"),
    ("audio run --out a --gain 0", "argument --gain: expected a finite number > 0"),
    ("audio run --out a --gain 1e12", "would clip this batch"),  # fails after synthesis: nothing is left
    ("audio run --out other", "--out 'other': a folder of other files (no audio.json)"),
    ("render run --out f.png --width 0", "argument --width: expected an integer >= 16"),
    ("render run --out f.png --width -5", "argument --width: expected an integer >= 16"),
    ("render run --out f.png --width 100000 --height 100000", "argument --width: expected an integer >= 16 and "
     "<= 16384"),
    ("render run --out f.png --fps 0", "argument --fps: expected a finite number > 0"),
    ("render run --out f.png --time -1", "argument --time: expected a finite number >= 0"),
    ("render run --out f.mp4 --width 16384 --height 16384 --variants 0-1 --max-memory 4G", "render: would need about"),
    ("export-usd run --out s.usda --fps 1e300", "argument --fps: expected a finite number > 0 and <= 1000"),
    ("export-usd run --out s.usda --fps 1000000", "argument --fps: expected a finite number > 0 and <= 1000"),
    ("export-usd run --out s.usda --fps 1000 --max-memory 1M", "export-usd: would need about"),
    ("report basic-stroke -o variants=100000000", "over the limit of"),
    ("report basic-stroke --device tpu:7", "argument --device: expected cpu, cuda or cuda:N"),
    ("report binary.toml", "binary.toml: expected a scenario file (TOML) in UTF-8, found binary data"),
    # sweeps and dataset folders
    ("sweep binary.toml --out d", "binary.toml: expected a sweep file (TOML) in UTF-8, found binary data"),
    ("sweep good.toml --out plain-file", "--out 'plain-file': expected a dataset folder, found a file"),
    ("sweep good.toml --out other", "--out 'other': exists and is not empty; pass --resume"),
    ("sweep good.toml --out other --resume", "--out 'other': has no manifest.json but holds notes.txt"),
    ("sweep good.toml --out d --batch-size 0", "argument --batch-size: expected an integer >= 1"),
    ("sweep good.toml --out d --seed -3", "argument --seed: expected an integer >= 0"),
    ("sweep latin-huge.toml --out d", "latin strata"),
    ("sweep grid-huge.toml --out d --max-memory 2G", "manifest"),
    ("sweep late-bad.toml --out d", "'axes.drum.modes' = 50: membrane timpano has 6 measured modes"),
    ("sweep good.toml --out foreign-dataset --resume", "foreign-dataset/manifest.json: not a warp-percussion-dataset"),
    ("sweep good.toml --out truncated-dataset --resume", "truncated-dataset/manifest.json: not a readable JSON"),
    (f"sweep good.toml --out d --device {MISSING_GPU}", "does not exist"),
]


def _tree(folder):
    """Every path under ``folder`` (hidden ones included), a file with its size and modification time."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else "folder"
            for p in sorted(folder.rglob("*"))}


def _main(args: list[str]) -> int:
    try:
        return main(["--quiet", *args])
    except SystemExit as exc:  # argparse's errors
        return exc.code


def _assert_refused(args, message, capsys) -> str:
    code = _main(args)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, err
    assert "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert message in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("command, message", CASES, ids=[c for c, _ in CASES])
def test_bad_input_exits_2_with_one_line_and_leaves_nothing_behind(work, command, message, capsys, monkeypatch):
    """Exit 2, one line naming the file or option and what was expected, no traceback, the folder unchanged;
    no case gets as far as a simulation."""
    monkeypatch.chdir(work)
    monkeypatch.setattr(warp_percussion.pipeline.run, "simulate", _no_simulation)
    before = _tree(work)
    _assert_refused(command.split(), message.format(work=work), capsys)
    assert _tree(work) == before


def _no_simulation(*args, **kwargs):
    raise AssertionError("bad input reached the simulation")


class _FullDisk:
    """A file object whose writes fail as on a full disk."""

    def __init__(self, *args, **kwargs):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def write(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("command, name", [("schema --out schema.json", "schema.json"),
                                           ("export-model --out adult.xml", "adult.xml")])
def test_a_full_disk_leaves_no_file_and_names_the_users_path(tmp_path, command, name, capsys, monkeypatch):
    """schema and export-model write through the atomic writer: ENOSPC mid-write leaves neither a
    truncated file nor a temporary, and the message names the user's file, not the temporary."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(warp_percussion.core.files, "open", _FullDisk, raising=False)
    line = _assert_refused(command.split(), f"{name}: cannot write it: No space left on device", capsys)
    assert ".tmp" not in line and list(tmp_path.iterdir()) == []


def test_a_read_only_out_is_refused_before_the_simulation(tmp_path, capsys, monkeypatch):
    """`run --out` on a read-only file system (mkdir raising EROFS) stops before any simulation."""
    def read_only(self, *args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(warp_percussion.pipeline.run, "simulate", _no_simulation)
    monkeypatch.setattr("pathlib.Path.mkdir", read_only)
    _assert_refused(["run", "basic-stroke", "--out", "ro/run"], "--out 'ro/run': cannot create a folder there: "
                    "Read-only file system", capsys)
    assert list(tmp_path.iterdir()) == []


def test_a_second_writer_of_a_dataset_folder_is_refused_naming_the_holder(work, tmp_path, capsys, monkeypatch):
    """While one process holds a dataset folder's lock, a sweep into it exits 2 naming pid, host and start."""
    monkeypatch.chdir(work)
    folder = tmp_path / "data"
    folder.mkdir()
    with exclusive_lock(folder, "sweep"):
        line = _assert_refused(["sweep", "good.toml", "--out", str(folder)], "in use by another sweep (pid "
                               f"{os.getpid()} on ", capsys)
        assert "started 20" in line
        assert _main(["sweep", "good.toml", "--out", str(folder), "--resume"]) == 2
    assert list(folder.iterdir()) == []  # the lock file goes with its holder


def test_a_run_killed_while_it_simulates_leaves_no_run_folder(tmp_path):
    """`run --out` writes into a hidden sibling and renames it at the end: SIGKILL mid-run leaves the
    folder unwritten (and an earlier run there untouched); the next writer deletes the killed one's
    temporary, and a failing writer leaves nothing."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text("{}")  # an earlier run folder
    proc = subprocess.Popen([sys.executable, "-m", "warp_percussion.cli", "--quiet", "run", "basic-stroke", "--out",
                             str(out), "-o", "sim.duration=30"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".run.*.tmp")):
        assert proc.poll() is None and time.monotonic() < deadline, "the run ended before writing"
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"] and (out / "summary.json").read_text() == "{}"
    with pytest.raises(RuntimeError), atomic_folder(out, marker="summary.json", what="run") as live:
        assert list(tmp_path.glob(".run.*.tmp")) == [live]  # the killed run's temporary is gone, this one lives
        raise RuntimeError("a failing writer")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def _numeric_keys(schema: dict, prefix: str = "") -> list[str]:
    keys = []
    for name, spec in schema.items():
        if isinstance(spec, dict):
            keys += _numeric_keys(spec, f"{prefix}{name}.")
        elif isinstance(spec, Field) and set(spec.kind) <= {int, float} and spec.choices is None:
            keys.append(prefix + name)
    return keys


NUMERIC_KEYS = _numeric_keys(SCHEMA)
VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**40, 10**40), st.booleans(),
                   st.text(max_size=4), st.lists(st.floats(), max_size=4))


@pytest.fixture(scope="module")
def basic():
    return load_scenario("basic-stroke")


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(NUMERIC_KEYS), value=VALUES)
@example(key="sim.duration", value=1.149067507965788e302)  # parts near the largest float: their sum overflowed
def test_any_value_of_a_numeric_key_is_taken_within_its_range_or_refused_naming_it(basic, key, value):
    """Whatever value a numeric scenario key gets, the scenario either holds it within the schema's
    bounds (finite) and its memory estimate is a finite number, or the refusal is a one-line
    UserError naming the key; nothing else escapes."""
    try:
        scenario = basic.with_overrides({key: value})
    except UserError as exc:
        assert repr(key) in str(exc) and "\n" not in str(exc)
        return
    got = scenario[key]
    spec, _ = lookup_field(key)
    for item in (got if isinstance(got, list) else [got]):
        if item is None:
            continue
        assert math.isfinite(item)
        assert spec.gt is None or item > spec.gt
        assert spec.ge is None or item >= spec.ge
        assert spec.le is None or item <= spec.le
    try:
        estimate = memory_estimate(scenario)
    except UserError as exc:  # a value the schema allows but a body refuses (e.g. a zero-length IK damping)
        assert "\n" not in str(exc)
        return
    assert np.isfinite(estimate.total) and estimate.total > 0


def test_the_memory_check_counts_a_reference_per_rehearsed_variant():
    """A rehearsed batch plays one reference per variant (its learned command), so the estimate that guards a
    run counts one per variant in hybrid mode with rehearsals, and one shared reference otherwise."""
    base = load_scenario("basic-stroke")
    shared = memory_estimate(base, variants=1000).parts["references"]
    rehearsed = memory_estimate(base.with_overrides({"control.rehearsals": 3}), variants=1000)
    assert rehearsed.parts["references"] == pytest.approx(1000 * shared) and "control.rehearsals" in rehearsed.drivers
    joint = memory_estimate(base.with_overrides({"control.rehearsals": 3, "control.mode": "joint"}), variants=1000)
    assert joint.parts["references"] == pytest.approx(shared)


def _file_size_limit():
    """In the child: writes past 64 KiB fail (EFBIG) as they would on a full disk, without the signal."""
    import resource

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))


def test_a_usd_stage_the_disk_cannot_hold_is_one_line_and_no_file(work, tmp_path):
    """export-usd whose writes fail part-way (a file-size limit stands in for a full disk: pxr fails
    one buffer flush after another) exits 2 with one line naming the stage and the reason, not pxr's
    error per buffer, and leaves neither the stage nor its temporary."""
    out = tmp_path / "stage.usda"
    proc = subprocess.run([sys.executable, "-m", "warp_percussion.cli", "--quiet", "export-usd", str(work / "run"),
                           "--out", str(out)], preexec_fn=_file_size_limit, capture_output=True, text=True)
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr[:2000]
    assert lines[0] == f"error: {out}: USD could not write the file: File too large; free some space or choose " \
                       "another --out"
    assert list(tmp_path.iterdir()) == []
