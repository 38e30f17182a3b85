"""The command line: a run writes its files; each kind of bad input gets its message and exit status 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from warp_percussion.bodies.reference import Reference, save_reference
from warp_percussion.cli.main import main
from warp_percussion.mocap.c3d import write_c3d
from warp_percussion.mocap.captures import MarkerCapture
from warp_percussion.pipeline.scenario import DEFAULT_DURATION, load_scenario


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "warp_percussion.cli", "--quiet", *args], capture_output=True,
                          text=True, timeout=600)


def test_run_writes_summary_and_trajectories(tmp_path):
    """`run basic-stroke --out DIR` prints a summary and writes summary.json and trajectories.npz shaped (V, T, ...)."""
    out = tmp_path / "run"
    proc = run_cli("run", "basic-stroke", "--out", str(out), "-o", "sim.duration=0.5", "-o", "variants=3")
    assert proc.returncode == 0, proc.stderr
    assert "tip RMS" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["variants"] == 3
    with np.load(out / "trajectories.npz") as z:
        assert z["q"].shape == (3, z["time"].shape[0], 8)
        assert z["tip"].shape == (3, z["time"].shape[0], 1, 3)
        assert np.isclose(z["time"][-1], 0.5)
        tip_rms = np.sqrt(np.mean(np.sum((z["tip"] - z["tip_ref"]) ** 2, axis=-1), axis=(1, 2)))
    assert np.allclose(summary["metrics"]["tip_rms_error"], tip_rms, rtol=1e-9)
    assert 1e-4 < tip_rms[0] < 0.1  # the tip moved off its reference, but tracked it


def _bad_reference(tmp_path, nan=False, frames=100):
    q = np.zeros((frames, 8))
    if nan:
        q[40:43, 3] = np.nan
    path = tmp_path / "ref.npz"
    save_reference(Reference(rate=250.0, q=q, tip=np.zeros((frames, 1, 3))), path)
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[reference]\nkind = "file"\nfile = "{path.name}"\n[sim]\nduration = 0.3\n')
    return scenario


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "basic-stroke", "-o", "sim.dt=0"], "'sim.dt': expected a value >= 1e-06"),
        (["run", "basic-stroke", "-o", "sim.dt=-0.001"], "'sim.dt': expected a value >= 1e-06"),
        (["run", "basic-stroke", "-o", "character.stature=0"], "'character.stature': expected a value > 0"),
        (["run", "basic-stroke", "-o", "character.body_mass=-70"], "'character.body_mass'"),
        (["run", "basic-stroke", "-o", "character.params.stick_length=-0.4"], "'stick_length' must be a positive"),
        (["run", "basic-stroke", "-o", "character.preset=child"], "expected one of ['adult', 'adult_two_hands']"),
        (["run", "basic-stroke", "-o", "character.params.statue=1"], "did you mean 'stature'"),
        (["run", "basic-stroke", "-o", "control.mdoe=joint"], "did you mean 'control.mode'"),
        (["run", "no-such-scenario"], "neither a bundled scenario nor a file"),
        (["export-model", "--character", "robot"], "unknown character 'robot'"),
    ],
)
def test_bad_input_exits_2_with_message(args, message, capsys):
    """Each bad input names the key and what was expected, exits 2 and prints no traceback."""
    assert main(["--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err


def test_nan_and_short_references_are_refused(tmp_path, capsys):
    """A NaN in a reference and a reference shorter than the run each get a message naming frames or lengths."""
    assert main(["--quiet", "run", str(_bad_reference(tmp_path, nan=True))]) == 2
    assert "NaN or infinite values at 3 frame(s), first at frame 40" in capsys.readouterr().err
    assert main(["--quiet", "run", str(_bad_reference(tmp_path, frames=20))]) == 2
    assert "but the run needs 0.3000 s" in capsys.readouterr().err


def test_run_follows_the_reference_unless_told_otherwise(tmp_path):
    """Without sim.duration a file reference (100 frames at 250 Hz) and a capture (60 frames at 120 Hz) give
    the run their whole length; other references keep 2 s, or reference.duration."""
    scenario = _bad_reference(tmp_path)
    scenario.write_text(scenario.read_text().replace("[sim]\nduration = 0.3\n", ""))
    assert load_scenario(scenario)["sim.duration"] == pytest.approx(99 / 250.0)
    assert load_scenario(scenario, overrides=["sim.duration=0.2"])["sim.duration"] == 0.2
    write_c3d(tmp_path / "take.c3d", MarkerCapture(120.0, ("TIP",), np.full((60, 1, 3), 0.5)))
    capture = tmp_path / "capture.toml"
    capture.write_text('[reference]\nkind = "mocap"\n[mocap]\nfile = "take.c3d"\ntip = "TIP"\n')
    assert load_scenario(capture)["sim.duration"] == pytest.approx(59 / 120.0)
    assert load_scenario("basic-stroke", overrides={"sim.duration": None})["sim.duration"] == DEFAULT_DURATION
    assert load_scenario("french-legato", overrides={"sim.duration": None, "reference.duration": 3.5})["sim.duration"] == 3.5


def test_export_model_writes_mjcf_that_mujoco_loads(tmp_path):
    """`export-model` writes an MJCF that MuJoCo loads with 8 DOF and 7 position actuators."""
    mujoco = pytest.importorskip("mujoco")
    path = tmp_path / "adult.xml"
    assert main(["export-model", "--format", "mjcf", "--out", str(path)]) == 0
    m = mujoco.MjModel.from_xml_path(str(path))
    assert (m.nv, m.nu) == (8, 7)


def test_bench_sweep_times_a_sweep_end_to_end_against_the_kernel(capsys):
    """`bench --sweep gains --variants 4 --repeat 2 --format json`: the stages of the best run fit inside its
    end-to-end time, and the efficiency is the kernel's time over it."""
    assert main(["--quiet", "bench", "--sweep", "gains", "--variants", "4", "--repeat", "2", "--format", "json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["variants"] == 4 and result["steps"] == 1200 and result["repeat"] == 2
    assert set(result["stage_seconds"]) == {"references", "model", "simulation", "results", "writing"}
    assert 0 < sum(result["stage_seconds"].values()) <= result["pipeline_seconds"]
    assert result["variants_per_s"] == pytest.approx(4 / result["pipeline_seconds"])
    assert result["pipeline_efficiency"] == pytest.approx(result["kernel_seconds"] / result["pipeline_seconds"])


def test_version_names_the_package_warp_and_python():
    """`--version` prints the package's version (the one pyproject.toml reads) with Warp's and Python's."""
    import warp_percussion

    done = run_cli("--version")
    assert done.returncode == 0
    assert done.stdout.startswith(f"warp-percussion {warp_percussion.__version__} (warp ")


def test_quiet_run_prints_results_and_nothing_on_stderr():
    """Under --quiet a run prints its summary on stdout and nothing on stderr: no Warp banner, no
    native CUDA-driver warning (printed on a machine without a GPU), no progress bar."""
    done = run_cli("run", "basic-stroke", "-o", "variants=1", "-o", "sim.duration=0.1")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("scenario basic-stroke: 1 variant(s)")
    assert done.stderr == ""
