"""Files read back that must not be trusted as they are: a dataset whose shard changed on disk, a
sweep whose first variant is out of its body's reach, reference files whose arrays disagree.
Each damage is refused with one message naming the file and the array (or shard)."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from warp_percussion.bodies.reference import load_reference, save_reference
from warp_percussion.core.errors import UserError
from warp_percussion.gestures.ik import REACH_TOLERANCE
from warp_percussion.outputs.dataset import load_dataset, load_variants, run_sweep
from warp_percussion.pipeline.build import build_variants
from warp_percussion.pipeline.scenario import load_scenario
from warp_percussion.pipeline.sweep import load_sweep

REACH_SWEEP = """[sweep]
scenario = "french-legato"
method = "grid"
[set]
"sim.duration" = 0.6
"performer.strokes" = 1
"performer.jitter" = 0.0
[axes]
"character.stature" = [0.8, 1.74]
"""


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A two-variant sweep whose variant 0 (a 0.8 m character) cannot reach the snare."""
    folder = tmp_path_factory.mktemp("reach")
    (folder / "reach.toml").write_text(REACH_SWEEP)
    run_sweep(load_sweep(folder / "reach.toml"), folder / "data", batch_size=1)
    return folder / "data"


def test_a_sweep_flags_a_variant_out_of_reach_and_the_others_carry_on(dataset):
    """As the README promises: the unreachable variant (stature 0.8 m, its variant 0 the one the
    sweep builds first to check its input) is flagged with its IK miss (about 15 cm), the other
    plays its one stroke."""
    variants = load_variants(dataset)
    assert list(variants["character.stature"]) == [0.8, 1.74]
    assert variants["reach_error"][0] > 0.1 and variants["reach_error"][1] < REACH_TOLERANCE
    strikes = load_dataset(dataset)
    assert list(strikes.loc[strikes["variant"] == 1, "intended"]) == [0]


@pytest.mark.parametrize("kind", ["strikes", "variants"])
def test_a_shard_changed_on_disk_is_refused_naming_it(dataset, tmp_path, kind):
    """A shard file rewritten with altered values (a valid Parquet file, not a truncated one) no longer
    matches the sha256 its marker records: the readers refuse it naming the file and the shard,
    and read it as it is with verify=False."""
    copy = tmp_path / "data"
    shutil.copytree(dataset, copy)
    part = copy / kind / "part-00001.parquet"
    table = pd.read_parquet(part)
    column = "time" if kind == "strikes" else "tip_rms_error"
    table[column] = table[column] + 1.0
    table.to_parquet(part, index=False)
    read = load_dataset if kind == "strikes" else load_variants
    with pytest.raises(UserError, match=rf"{kind}/part-00001\.parquet: shard 1 changed since the sweep wrote it"):
        read(copy)
    altered = read(copy, verify=False)
    original = read(dataset)
    np.testing.assert_allclose(altered[column].iloc[-1], original[column].iloc[-1] + 1.0)


@pytest.fixture(scope="module")
def reference_arrays(tmp_path_factory):
    """The arrays of a saved three-stroke french-legato reference (1 s at 250 Hz, one hand)."""
    scenario = load_scenario("french-legato", overrides={"sim.duration": 1.0, "performer.strokes": 3})
    _, _, references, _ = build_variants([scenario])
    path = save_reference(references[0], tmp_path_factory.mktemp("ref") / "good.npz")
    assert load_reference(path).strikes.count == 3
    return dict(np.load(path))


def _with(arrays, **changes):
    """``arrays`` with some replaced (None: left out)."""
    return {k: v for k, v in {**arrays, **changes}.items() if v is not None}


REFERENCE_DAMAGE = [
    ("late-strike", lambda a: _with(a, strike_time=a["strike_time"] + 10.0),
     "'strike_time' holds 10.4 at index 0; expected a time inside the take, 0-1 s"),
    ("second-hand", lambda a: _with(a, strike_hand=a["strike_hand"] + 1),
     "'strike_hand' holds 1 at index 0; expected a hand index in 0-0"),
    ("short-tip", lambda a: _with(a, tip=a["tip"][:-1]),
     "'tip': expected numbers of shape (frames, hands, 3), found float64 shape (250, 1, 3) (so far frames = 251"),
    ("nan-angle", lambda a: _with(a, q=np.where(np.arange(a["q"].size).reshape(a["q"].shape) == 9, np.nan, a["q"])),
     "'q': NaN or infinite values at 1 frame(s), first at frame 1 (t = 0.0040 s); expected finite numbers"),
    ("backwards", lambda a: _with(a, strike_time=a["strike_time"][::-1].copy()),
     "'strike_time' of hand 0 goes back in time after 0.948 s"),
    ("negative-rate", lambda a: _with(a, rate=np.array(-250.0)), "'rate': expected a positive number of Hz"),
    ("flat-positions", lambda a: _with(a, strike_position=a["strike_position"][:, :2]),
     "'strike_position': expected numbers of shape (strikes, 3)"),
    ("list-meta", lambda a: _with(a, meta=np.array("[1]")), "'meta': expected a JSON object (text), found '[1]'"),
    ("no-tip", lambda a: _with(a, tip=None), "is not a warp-percussion reference: missing array(s) tip"),
    ("infinite-speed", lambda a: _with(a, strike_velocity=np.full(3, np.inf)), "'strike_velocity' holds inf"),
]


@pytest.mark.parametrize("name, damage, message", REFERENCE_DAMAGE, ids=[c[0] for c in REFERENCE_DAMAGE])
def test_a_reference_file_whose_arrays_disagree_is_refused_naming_the_array(reference_arrays, tmp_path, name,
                                                                          damage, message):
    """Each damaged reference (written with numpy itself, as another tool would) is refused naming the
    file and the array; the undamaged arrays load."""
    path = tmp_path / f"{name}.npz"
    np.savez(path, **damage(reference_arrays))
    with pytest.raises(UserError) as error:
        load_reference(path)
    assert str(error.value).startswith(f"reference file {str(path)!r}") and message in str(error.value)
    assert "\n" not in str(error.value)
    np.savez(tmp_path / "same.npz", **reference_arrays)
    assert json.loads(str(reference_arrays["meta"])) == load_reference(tmp_path / "same.npz").meta
