"""Bad scenario and sweep files: each gets one line naming the file, position, key, expected and found,
exit status 2, and no output folder."""

import pytest

from warp_percussion.cli.main import main
from warp_percussion.pipeline.scenario import key_position


def _check_refused(capsys, argv, out, *fragments):
    assert main(["--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, err
    assert not out.exists(), "a refused run left an output folder"


@pytest.mark.parametrize(
    "text, fragments",
    [
        ("[sim]\ndt = 1e-3 x\nduration = 0.3\n", ["s.toml:2:11: not valid TOML", "in 'dt = 1e-3 x'"]),
        ("[sim]\nduration = [1,\n", ["s.toml:2:15: not valid TOML"]),
        ("[sim]\nduration = 0.3\ndt = \"fast\"\n", ["s.toml:3:1: 'sim.dt': expected a number, found str 'fast'"]),
        ("[control]\nik_gian = 1.0\n", ["s.toml:2:1: 'control.ik_gian': unknown key", "did you mean 'control.ik_gain'"]),
        ("[control]\nik_nullspace_gain = 2.0\n", ["s.toml:2:1: 'control.ik_nullspace_gain': expected a value <= 1",
                                                  "found 2.0"]),
        ("[character]\nparams = { grip = \"fench\" }\n", ["grip", "fench"]),
        ("[reference]\nkind = \"file\"\nfile = \"missing.npz\"\n",
         ["s.toml:3:1: 'reference.file': expected an existing file, found 'missing.npz'"]),
        ("[reference]\nkind = \"mocap\"\n[mocap]\nfile = \"take1.c3d\"\n",
         ["s.toml:4:1: 'mocap.file': expected an existing file, found 'take1.c3d'"]),
    ],
    ids=["malformed", "unterminated", "wrong-type", "unknown-key", "out-of-range", "bad-param", "missing-reference", "missing-mocap"],
)
def test_bad_scenario_file_exits_2_without_output(tmp_path, capsys, text, fragments):
    """`run FILE --out DIR` on a bad file prints the file:line:col, key, expected and found, exits 2, writes nothing."""
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    _check_refused(capsys, ["run", str(scenario), "--out", str(tmp_path / "out")], tmp_path / "out", *fragments)


def test_override_errors_say_they_came_from_the_command_line(tmp_path, capsys):
    """A bad `-o key=value` is named as an override, not given a line of the file."""
    _check_refused(capsys, ["run", "basic-stroke", "-o", "sim.dt=-1", "--out", str(tmp_path / "o")], tmp_path / "o",
                   "override 'sim.dt': expected a value >= 1e-06, found -1.0")


def test_key_position_finds_tables_dotted_keys_and_inline_tables():
    """key_position gives the 1-based line and column of a key, or of the inline table that holds it."""
    text = 'seed = 1\n[control]\n  ks = 3.0\ndrum.tilt = 0.1\n[character]\nparams = { grip = "x" }\n'
    assert key_position(text, "seed") == (1, 1)
    assert key_position(text, "control.ks") == (3, 3)
    assert key_position(text, "control.drum.tilt") == (4, 1)
    assert key_position(text, "character.params.grip") == (6, 1)
    assert key_position(text, "sim.dt") is None


SWEEP_HEAD = '[sweep]\nscenario = "basic-stroke"\nmethod = "{method}"\n'


@pytest.mark.parametrize(
    "text, fragments",
    [
        ('[sweep]\nscenario = "basic-stroke"\n[axes]\n"control.ks" = [1, 2\n', ["sw.toml:4:", "not valid TOML"]),
        (SWEEP_HEAD.format(method="grid") + '[axes]\n"control.kss" = [1.0, 2.0]\n',
         ["'axes.control.kss': not a scenario key"]),
        (SWEEP_HEAD.format(method="grid") + '[axes]\n"control.ks" = { low = 1.0, high = 2.0 }\n',
         ["'axes.control.ks': method 'grid' needs values"]),
        (SWEEP_HEAD.format(method="random") + 'samples = 10\n[axes]\n"control.ik_nullspace_gain" = '
         '{ low = 0.5, high = 2.0 }\n', ["'axes.control.ik_nullspace_gain': expected a value <= 1, found 2.0"]),
        (SWEEP_HEAD.format(method="grid") + '[axes]\n"control.mode" = ["joint", "hybird"]\n',
         ["expected one of ['joint', 'hybrid'], found 'hybird'", "did you mean 'hybrid'"]),
        (SWEEP_HEAD.format(method="zip") + '[axes]\n"control.ks" = [1.0, 2.0]\n"control.kd" = [1.0]\n',
         ["method \"zip\" needs lists of one length"]),
        (SWEEP_HEAD.format(method="random") + '[axes]\n"control.ks" = [1.0, 2.0]\n',
         ["'sweep.samples': method 'random' needs the number of variants"]),
        (SWEEP_HEAD.format(method="grid") + '[axes]\n"character.params.stick_length" = [0.4, -0.4]\n',
         ["'axes.character.params.stick_length' = -0.4", "stick_length"]),
        ('[sweep]\nscenario = "no-such.toml"\n[axes]\n"control.ks" = [1.0]\n',
         ["'sweep.scenario' = 'no-such.toml'", "neither a bundled scenario nor a file"]),
        (SWEEP_HEAD.format(method="grid") + '[set]\n"sim.dt" = 0.5\n[axes]\n"control.ks" = [1.0]\n',
         ["override 'sim.dt': expected a value <= 0.01"]),
    ],
    ids=["malformed", "unknown-key", "range-in-grid", "out-of-range", "bad-choice", "zip-lengths", "no-samples",
         "bad-param", "missing-base", "bad-set"],
)
def test_bad_sweep_file_exits_2_without_output(tmp_path, capsys, text, fragments):
    """`sweep FILE --out DIR` on a bad sweep names the key and what was wrong, exits 2, creates no folder."""
    sweep = tmp_path / "sw.toml"
    sweep.write_text(text)
    _check_refused(capsys, ["sweep", str(sweep), "--out", str(tmp_path / "data")], tmp_path / "data", *fragments)


def test_sweep_refuses_a_folder_that_holds_something_else(tmp_path, capsys):
    """Without --resume, a non-empty output folder is refused (exit 2) and left as it was."""
    out = tmp_path / "data"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["--quiet", "sweep", "gains", "--out", str(out)]) == 2
    assert "pass --resume" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
