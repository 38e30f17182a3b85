"""A played take's swinging cymbals in its outputs: the crash's recorded tilt (``Recording.tilt``
through the play pipeline's motion) is the rotation of the crash's prim in the take's USD stage read
by pxr, of its meshes in the render, and two columns of ``motion.parquet`` read by pyarrow. The
rotations are built independently with scipy from the two angles about the plate's rest axes u and v
(``kernels/plate.py``: the rotation vector ``a u + b v``)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.pipeline.test_play import write_midi
from warp_percussion.bodies.kit import load_kit
from warp_percussion.pipeline.play import PlayOptions, play, prepare_take
from warp_percussion.score import read_score

RATE = 100.0
"""Motion rate [Hz]; the stage is written at this rate, so its time code k is recorded frame k."""


@pytest.fixture(scope="module")
def kit():
    return load_kit("rock")


@pytest.fixture(scope="module")
def crashed(tmp_path_factory, kit):
    """Two loud crash notes and a snare note, played once (no rehearsal) with the motion at 100 Hz."""
    path = write_midi(tmp_path_factory.mktemp("score") / "crash.mid", [(0.5, 49, 120), (0.9, 38, 90), (1.4, 49, 110)])
    (result,) = play([prepare_take(read_score(path), kit, name="crash")], kit, PlayOptions(passes=0, motion_rate=RATE))
    return result


def _rotation(drum, tilt) -> np.ndarray:
    """scipy's rotation (3, 3) of the plate ``drum`` turned by ``tilt`` (a, b) [rad] about its rest u and v."""
    u, v, _ = drum.frame()
    return Rotation.from_rotvec(tilt[0] * u + tilt[1] * v).as_matrix()


def test_the_struck_crash_swings_in_the_motion(crashed, kit):
    """The crash was struck and its recorded tilt swings by more than 0.5°; the drums record none."""
    crash = kit.index("crash")
    tilt = crashed.motion["tilt"]
    assert tilt.shape == (crashed.motion["time"].shape[0], kit.piece_count, 2)
    assert np.sum(crashed.strikes["piece"] == "crash") >= 1
    assert np.abs(tilt[:, crash]).max() > np.radians(0.5)
    fixed = [p for p, piece in enumerate(kit.pieces) if piece.drum.plate_inertia == 0.0]
    assert not tilt[:, fixed].any()


def test_the_stage_turns_the_crash_by_its_recorded_tilt(crashed, kit, tmp_path):
    """pxr reads the crash's prim at every time code as its rest frame turned by scipy's rotation of
    the recorded tilt (1e-6); the snare's prim stays at its rest frame."""
    from pxr import Usd, UsdGeom

    from warp_percussion.outputs.usd import export_take_usd

    stage = Usd.Stage.Open(str(export_take_usd(crashed, kit, tmp_path / "take.usda", fps=RATE)))
    tilt = crashed.motion["tilt"].astype(np.float64)
    frames = np.arange(tilt.shape[0])
    assert stage.GetEndTimeCode() == frames[-1]
    for name in ("crash", "snare"):
        drum = kit.pieces[kit.index(name)].drum
        prim = UsdGeom.Xformable(stage.GetPrimAtPath(f"/World/Kit/{name}"))
        worst = 0.0
        for k in frames:
            pose = np.array(prim.ComputeLocalToWorldTransform(float(k))).T  # USD's row vectors
            expected = _rotation(drum, tilt[k, kit.index(name)]) @ drum.frame().T
            worst = max(worst, np.abs(pose[:3, :3] - expected).max())
            assert np.allclose(pose[:3, 3], drum.center, atol=1e-9)
        assert worst < 1e-6, name
    peak = int(np.argmax(np.abs(tilt[:, kit.index("crash")]).max(-1)))
    pose = np.array(UsdGeom.Xformable(stage.GetPrimAtPath("/World/Kit/crash")).ComputeLocalToWorldTransform(
        float(peak))).T
    assert np.degrees(np.arccos(np.clip(pose[:3, 2] @ kit.pieces[kit.index("crash")].drum.normal, -1, 1))) > 0.5


def test_motion_parquet_has_each_plates_tilt(crashed, kit, tmp_path):
    """pyarrow reads ``<plate>_tilt_u/_tilt_v`` for the crash, ride and hi-hat (the recorded angles
    as float32) and no tilt column for a drum."""
    import pyarrow.parquet as pq

    from warp_percussion.pipeline.take_tables import motion_table

    motion_table(crashed, kit).to_parquet(tmp_path / "motion.parquet", index=False)
    table = pq.read_table(tmp_path / "motion.parquet")
    plates = [p.name for p in kit.pieces if p.drum.plate_inertia > 0.0]
    assert sorted(plates) == ["crash", "hihat", "ride"]
    assert [c for c in table.column_names if "_tilt_" in c] == [f"{p}_tilt_{a}" for p in plates for a in "uv"]
    crash = kit.index("crash")
    for axis, suffix in enumerate("uv"):
        np.testing.assert_array_equal(table.column(f"crash_tilt_{suffix}").to_numpy(),
                                      crashed.motion["tilt"][:, crash, axis])


def test_the_render_turns_the_crash_by_its_recorded_tilt(crashed, kit):
    """The take's render moves the crash's head, shell and rim at each frame by scipy's rotation of the
    recorded tilt about the crash's centre; only the three plates move."""
    from warp_percussion.outputs.render import _take_scene

    scene = _take_scene(crashed, kit, RATE, (160, 120))
    try:
        assert sorted(p for p, _, _ in scene.plates[0]) == sorted(
            p for p, piece in enumerate(kit.pieces) if piece.drum.plate_inertia > 0.0)
        (actors,) = [a for p, a, _ in scene.plates[0] if p == kit.index("crash")]
        drum = kit.pieces[kit.index("crash")].drum
        tilt = crashed.motion["tilt"][:, kit.index("crash")].astype(np.float64)
        for k in range(0, tilt.shape[0], 7):
            scene.pose(k)
            rotation = _rotation(drum, tilt[k])
            for actor in actors:
                motion = np.array(actor.user_matrix)
                assert np.allclose(motion[:3, :3], rotation, atol=1e-6)
                assert np.allclose(motion[:3, 3], drum.center - rotation @ drum.center, atol=1e-6)
    finally:
        scene.plotter.close()
