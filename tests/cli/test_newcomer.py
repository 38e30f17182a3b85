"""What a newcomer meets first (issue 21): a reader that closes the pipe early costs no result, the
``--help`` examples use a scenario that strikes the drum, the Python API is as quiet as the CLI, and
``print(reference)`` is one line."""

import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.mocap.capture_fixtures import STACCATO, generate_take
from warp_percussion.cli.main import EPILOG, EXAMPLES, main
from warp_percussion.core.progress import ProgressBar
from warp_percussion.mocap.c3d import write_c3d
from warp_percussion.mocap.captures import MarkerCapture
from warp_percussion.outputs.render import LEGEND, STILL_FORMATS, render
from warp_percussion.outputs.shapes import COLORS
from warp_percussion.pipeline.run import run_scenario
from warp_percussion.pipeline.scenario import bundled_scenarios

SHORT_RUN = ["-o", "variants=1", "-o", "sim.duration=1.0", "-o", "performer.strokes=2"]
"""Overrides that make french-legato a one-variant, two-stroke, one-second run."""


def with_stdout_closed(*args) -> subprocess.CompletedProcess:
    """``warp-percussion ARGS`` whose standard output is a pipe already closed by its reader (as
    ``| head -0`` leaves it): every write to it fails with EPIPE."""
    read, write = os.pipe()
    os.close(read)
    try:
        return subprocess.run([sys.executable, "-m", "warp_percussion.cli", *map(str, args)], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=600, check=False)
    finally:
        os.close(write)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A short french-legato run folder written by the CLI."""
    out = tmp_path_factory.mktemp("newcomer") / "legato"
    assert main(["--quiet", "run", "french-legato", "--out", str(out), *SHORT_RUN]) == 0
    return out


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """A capture-like take of two strokes on a head at z = 0.9 m, written as a C3D file in millimetres."""
    take = generate_take(STACCATO, head=np.array([0.5, 0.0, 0.9]), strokes=2, seed=5)
    path = tmp_path_factory.mktemp("capture") / "take.c3d"
    write_c3d(path, MarkerCapture(take.rate, ("TIP",), take.tip[:, None]), units="mm")
    return path


CLOSED_PIPE_CASES = {
    # name: (arguments with {run}, {capture}, {notes} and {out} filled in, what {out} is)
    "run": (["run", "french-legato", "--out", "{out}", *SHORT_RUN], "legato"),
    "report": (["report", "french-legato", "--no-sizes", "--out", "{out}", *SHORT_RUN], "report"),
    "import-mocap": (["import-mocap", "{capture}", "--tip", "TIP", "--drum", "timpano", "--head-normal", "0,0,1",
                      "--shoulder", "0.3,-0.2,1.35", "--scale", "1", "--out", "{out}"], "take.npz"),
    "export-usd": (["export-usd", "{run}", "--out", "{out}"], "legato.usda"),
    "audio": (["audio", "{run}", "--out", "{out}"], "audio"),
    "play": (["play", "{notes}", "--passes", "0", "--out", "{out}"], "perf"),
    "export-model": (["export-model", "--out", "{out}"], "adult.xml"),
    "schema": (["schema", "--out", "{out}"], "schema.json"),
}
WALL_CLOCK_KEYS = ("wall_time", "wall_time_s", "elapsed_s")
"""The only values of an output that may differ between two runs of one command: how long it took."""


@pytest.fixture(scope="module")
def notes(tmp_path_factory):
    """A two-bar note list (kick, snare, hi-hat at 100 bpm) for ``play``."""
    path = tmp_path_factory.mktemp("notes") / "bars.csv"
    eighths = np.arange(16) * 0.3
    rows = [(t, 42, 80) for t in eighths] + [(t, 36, 100) for t in eighths[::4]] + [(t, 38, 90) for t in eighths[2::4]]
    path.write_text("time,note,velocity\n" + "".join(f"{t:.3f},{n},{v}\n" for t, n, v in sorted(rows)))
    return path


def _contents(out: Path) -> dict:
    """Every file under ``out`` (or ``out`` itself) by relative path: its bytes, or for JSON and CSV its
    data without the wall-clock keys and columns."""
    import pandas as pd

    def drop_clock(value):
        if isinstance(value, dict):
            return {k: drop_clock(v) for k, v in value.items() if k not in WALL_CLOCK_KEYS}
        return [drop_clock(v) for v in value] if isinstance(value, list) else value

    def read(path: Path):
        if path.suffix == ".json":
            return drop_clock(json.loads(path.read_text()))
        if path.suffix == ".csv":
            table = pd.read_csv(path)
            return table.drop(columns=[c for c in WALL_CLOCK_KEYS if c in table]).to_dict("list")
        return path.read_bytes()

    files = sorted(p for p in out.rglob("*") if p.is_file()) if out.is_dir() else [out]
    return {str(p.relative_to(out.parent)): read(p) for p in files}


@pytest.mark.parametrize("case", sorted(CLOSED_PIPE_CASES))
def test_a_closed_stdout_costs_no_result(case, run_dir, capture, notes, tmp_path):
    """Each command run with its standard output closed by the reader (``... | head -1``) exits 0 with
    no traceback or error (its progress and logs on standard error included) and writes exactly what
    the same command writes to an open terminal: the same files, byte for byte (JSON and CSV files less
    their wall-clock times)."""
    args, name = CLOSED_PIPE_CASES[case]
    outs = {kind: tmp_path / kind / name for kind in ("closed", "open")}
    for kind, out in outs.items():
        out.parent.mkdir()
        filled = [a.format(run=run_dir, capture=capture, notes=notes, out=out) for a in args]
        if kind == "closed":
            proc = with_stdout_closed(*filled)
        else:
            proc = subprocess.run([sys.executable, "-m", "warp_percussion.cli", *filled], capture_output=True,
                                  text=True, timeout=600, check=False)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert "Traceback" not in proc.stderr and "error:" not in proc.stderr, proc.stderr[-2000:]
    closed, opened = (_contents(out) for out in outs.values())
    assert len(closed) > 0 and closed.keys() == opened.keys(), case
    for key in closed:
        assert closed[key] == opened[key], key


def test_help_survives_a_closed_stdout():
    """``--help | head -1``: exit 0, no traceback."""
    proc = with_stdout_closed("run", "--help")
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr


def example_scenarios() -> dict[str, list[str]]:
    """Bundled scenarios named by the ``--help`` examples of ``run`` and ``report``: name -> example lines."""
    named: dict[str, list[str]] = {}
    for line in (EPILOG + "\n".join(EXAMPLES.values())).splitlines():
        match = re.search(r"warp-percussion (?:run|report) (\S+)", line)
        if match and not match.group(1).endswith(".toml") and not match.group(1).startswith("runs/"):
            named.setdefault(match.group(1), []).append(line.strip())
    return named


def test_help_examples_name_bundled_scenarios_that_strike():
    """Every scenario a ``--help`` example runs is bundled and strikes the drum: one variant of it,
    as bundled, hits the head at least once per intended stroke (``basic-stroke`` never touches it)."""
    named = example_scenarios()
    assert named, "no example runs a bundled scenario"
    bundled = bundled_scenarios()
    for name, lines in named.items():
        assert name in bundled, lines
        result = run_scenario(name, overrides={"variants": 1}, device="cpu")
        intended = sum(result.references[k].strikes.count for k in result.reference_index)
        head = result.strikes[result.strikes["surface"] == "head"]
        assert intended > 0 and len(head) >= intended, (name, len(head), intended, lines)


SWEEP_FRACTIONS = [0, 1.0] + [1 / 12] * 8 + [1 / 24] * 16 + [1 / 3] * 3 + [1.0] * 3 + [0.25] * 4
"""A 7-variant sweep's progress calls as run_sweep makes them: thirds of batches, in float (they sum
to 7.000000000000002)."""


@pytest.mark.parametrize("total, calls", [(10_400, [0, 5200, 5200]), (7, SWEEP_FRACTIONS)], ids=["run", "sweep"])
def test_progress_bar_shows_no_idle_bars_and_never_passes_its_total(total, calls, capsys):
    """A bar is drawn once it starts (one 0 % line at most, not three), ends at its total exactly
    though float fractions sum past it, and warns nothing (tqdm's "clamping frac" and a negative ETA
    came from a count past the total)."""
    assert sum(calls) >= total
    bar = ProgressBar(total, "variant")
    assert capsys.readouterr().err == ""  # nothing before the work starts
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for count in calls:
            bar(count)
        assert bar.bar.n == total
        bar.bar.refresh()
        bar.close()
    err = capsys.readouterr().err
    assert len(re.findall(r"\b0%\|", err)) <= 1, err
    assert "<-" not in err and "clamping" not in err, err


@pytest.fixture(scope="module")
def still(struck_run, tmp_path_factory):
    """The struck run's first frame rendered as a PNG, 640 x 480, as an RGB array."""
    path = render(struck_run, tmp_path_factory.mktemp("still") / "frame.png", time=0.0, size=(640, 480))
    return np.asarray(Image.open(path).convert("RGB")).astype(float)


@pytest.mark.parametrize("suffix", [".jpg", ".JPEG", ".bmp", ".tif", ".tiff", ".PNG"])
def test_every_still_format_pyvista_writes_is_rendered(suffix, struck_run, still, tmp_path):
    """Each still suffix pyvista's screenshot knows, in either case, is written in its own format (as
    Pillow reads it) with the PNG's pixels: the same bits where the format is lossless, JPEG within
    its loss."""
    path = render(struck_run, tmp_path / f"frame{suffix}", time=0.0, size=(640, 480))
    with Image.open(path) as image:
        assert image.format == STILL_FORMATS[suffix.lower()]
        pixels = np.asarray(image.convert("RGB")).astype(float)
    assert pixels.shape == still.shape
    assert np.abs(pixels - still).mean() < (3.0 if image.format == "JPEG" else 1e-9)


def test_renders_name_their_lines_in_a_legend(still):
    """The lower-left corner of a view holds the legend: a line of the simulated tip's colour above
    one of the reference's, above a dot of the strike markers' colour (the paths themselves are far
    from that corner)."""
    corner = still[360:, :240]
    rows = {}
    for label, role, _ in LEGEND:
        near = np.all(np.abs(corner - 255 * np.array(COLORS[role])) < 40, axis=-1)
        assert near.sum() > 20, (label, near.sum())
        rows[label] = np.nonzero(near)[0].mean()
    assert rows["simulated tip"] < rows["reference tip"] < rows["strike"], rows


API_SCRIPT = """
import warp
import warp_percussion as wpc
{after}
result = wpc.run_scenario("french-legato", overrides={{"variants": 1, "sim.duration": 1.0, "performer.strokes": 2}},
                          device="cpu")
print("strikes", len(result.strikes))
"""


@pytest.mark.parametrize("after, quiet", [("", True), ("warp.config.log_level = warp.LOG_INFO", False)],
                         ids=["default", "asked"])
def test_the_python_api_is_as_quiet_as_the_cli(after, quiet):
    """A script (or notebook) that imports the package and runs a scenario prints no Warp banner and
    no line per kernel module loaded, unless it sets Warp's log level to INFO after the import."""
    proc = subprocess.run([sys.executable, "-c", API_SCRIPT.format(after=after)], capture_output=True,
                          text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert re.search(r"^strikes [1-9]", proc.stdout, re.M), proc.stdout
    text = proc.stdout + proc.stderr
    chatter = re.search(r"Warp \S+ initialized|^Module \S+ .*load on device", text, re.M)
    assert (chatter is None) == quiet, text[-2000:]


def test_print_reference_is_one_line(snare):
    """``print(reference)`` gives one short line with the frame count, rate, duration, hands, DOF and
    intended strikes (a dataclass repr dumped every array), and the strikes alone one line too."""
    import warp_percussion as wpc

    arm = wpc.load_character("adult", grip="french")
    ref = wpc.perform(arm, snare, grip="french", articulation="legato", tempo=120, strokes=4)
    text = repr(ref)
    assert "\n" not in text and len(text) < 200, text
    assert text == (f"<Reference {ref.name!r}: {ref.q.shape[0]} frame(s) at {ref.rate:g} Hz "
                    f"({(ref.q.shape[0] - 1) / ref.rate:.3f} s), 1 hand(s), {ref.q.shape[1]} DOF, "
                    "4 intended strike(s), butt tracked>")
    assert str(ref) == text
    assert repr(ref.strikes) == (f"<IntendedStrikes: 4 strike(s), {ref.strikes.time.min():.3f}-"
                                 f"{ref.strikes.time.max():.3f} s>")


@pytest.mark.parametrize("override, message", [
    ("sim.dt=0", "override 'sim.dt': expected a value >= 1e-06, found 0.0"),
    ("control.mdoe=joint", "override 'control.mdoe': unknown key (did you mean 'control.mode'?)"),
    ("sim.dt.x=1", "override 'sim.dt.x': 'dt' is a value, not a table"),
    ("character.stature=-1", "override 'character.stature': expected a value > 0"),
])
def test_override_errors_name_the_override_not_the_installed_file(override, message, capsys):
    """A bad ``-o`` is one line that begins with the override and what was expected; it never points
    at the installed copy of the bundled scenario, which the user did not write."""
    assert main(["--quiet", "run", "french-legato", "-o", override]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {message}"), err
    assert str(bundled_scenarios()["french-legato"].parent) not in err and err.count("\n") == 1, err


@pytest.mark.parametrize("asked, recorded", [(300.0, 1000.0 / 3), (2000.0, 1000.0), (250.0, 250.0)])
def test_summary_records_the_record_rate_that_was_recorded(asked, recorded, tmp_path, caplog):
    """``sim.record_rate`` becomes a whole number of 1 ms steps per frame (at most one frame per
    step): summary.json's settings and info both hold the rate of the saved time axis, and a rate
    that was changed is named in a warning."""
    result = run_scenario("french-legato", overrides={"variants": 1, "sim.duration": 1.0, "performer.strokes": 2,
                                                      "sim.record_rate": asked}, device="cpu")
    summary = json.loads((result.save(tmp_path / "run") / "summary.json").read_text())
    with np.load(tmp_path / "run" / "trajectories.npz") as z:
        step = float(np.diff(z["time"]).mean())
    assert summary["settings"]["sim"]["record_rate"] == pytest.approx(recorded, rel=1e-9)
    assert summary["info"]["record_rate"] == pytest.approx(recorded, rel=1e-9)
    assert step == pytest.approx(1.0 / recorded, rel=1e-5)
    warned = [r.getMessage() for r in caplog.records if "'sim.record_rate'" in r.getMessage()]
    assert (len(warned) == 1) == (asked != recorded), warned


ROOT = Path(__file__).resolve().parents[2]


def readme_outputs() -> list[str]:
    """Paths the README's commands and Python examples write, relative to where they are run."""
    text = (ROOT / "README.md").read_text()
    found = re.findall(r"--out (\S+)", text) + re.findall(r"(?:save|export_usd|render|write_audio)\((?:result, )?"
                                                            r"\"([^\"]+)\"", text) + re.findall(r"open\(\"([^\"]+)\", \"w\"\)", text)
    return sorted({p for group in found for p in group.split("|") if not p.isupper()})


@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="not a git checkout")
def test_gitignore_covers_what_the_readme_writes():
    """Every file or folder a README command or example writes in the checkout is ignored by git."""
    paths = readme_outputs()
    assert {"runs/french-legato", "reports/french-legato", "data/a", "take.npz", "joint.usdc"} <= set(paths), paths
    proc = subprocess.run(["git", "check-ignore", "--no-index", "-v", "-n", *paths], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    unignored = [line.split("\t")[-1] for line in proc.stdout.splitlines() if line.startswith("::")]
    assert not unignored, unignored


PAPER = ("Hybrid Motion Control combining Inverse Kinematics and Inverse Dynamics Controllers for Simulating "
         "Percussion Gestures")


def test_license_and_citation_name_the_project_and_the_paper():
    """LICENSE is the Apache License 2.0 that pyproject.toml names; CITATION.cff names the project, its
    version and licence and cites the method's paper (Bouënard, Gibet, Wanderley, CASA 2009), which the
    README names too."""
    tomllib = pytest.importorskip("tomllib" if sys.version_info >= (3, 11) else "tomli")
    yaml = pytest.importorskip("yaml")
    from warp_percussion import __version__

    license_text = (ROOT / "LICENSE").read_text()
    assert license_text.split()[:4] == ["Apache", "License", "Version", "2.0,"]
    assert "END OF TERMS AND CONDITIONS" in license_text and len(license_text.splitlines()) > 170
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert (cff["cff-version"], cff["title"], cff["version"]) == ("1.2.0", project["name"], __version__)
    assert cff["license"] == project["license"]["text"] == "Apache-2.0"
    paper = cff["references"][0]
    assert " ".join(paper["title"].split()) == PAPER and paper["year"] == 2009 and "CASA 2009" in paper["conference"]["name"]
    assert [a["family-names"] for a in paper["authors"]] == ["Bouënard", "Gibet", "Wanderley"]
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert PAPER in readme and "CASA 2009" in readme and "CITATION.cff" in readme and "LICENSE" in readme


def test_every_api_name_the_readme_uses_exists():
    """Each ``warp_percussion.NAME`` / ``wpc.NAME`` the README calls is exported by the package
    (``warp_percussion.dataset.load_variants`` was not), and each dotted module path it names imports."""
    import importlib

    import warp_percussion

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    names = set(re.findall(r"\b(?:wpc|warp_percussion)\.([a-z_]+)\(", text))
    assert {"load_variants", "load_dataset", "run_scenario", "perform"} <= names, names
    missing = [n for n in sorted(names) if not hasattr(warp_percussion, n)]
    assert not missing, missing
    for module in sorted(set(re.findall(r"`(warp_percussion(?:\.[a-z_]+)+)`", text))):
        importlib.import_module(module)
