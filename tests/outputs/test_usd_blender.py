"""The exported stage as Blender imports it (a real importer, independent of pxr): every variant's
arm stays with its drum, the tips follow the simulation, strike markers show only at their strikes
and every solid carries its material.

Blender runs as its Python module ``bpy`` in a subprocess (it bundles its own USD, which must not
meet pxr's in one process). Skipped only where ``bpy`` is not installed for this Python.
"""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.blender import BPY_MISSING, run_blender
from warp_percussion.outputs.shapes import COLORS
from warp_percussion.outputs.usd import DEFAULT_FPS, export_usd

pytestmark = pytest.mark.skipif(BPY_MISSING, reason="bpy (Blender as a Python module) is not installed for this Python")

TIP_TOLERANCE = 5.0e-4
"""Largest allowed distance [m] between Blender's tip and the simulated tip, each relative to its drum."""

IMPORT_SCRIPT = r"""
import json, re, sys
import bpy

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.usd_import(filepath=sys.argv[1])
scene = bpy.context.scene

def path(obj):
    names = []
    while obj is not None:
        names.append(re.sub(r"\.\d{3}$", "", obj.name))
        obj = obj.parent
    return "/" + "/".join(reversed(names))

objects = {path(o): o for o in bpy.data.objects}
out = {"paths": sorted(objects), "frame_start": scene.frame_start, "frame_end": scene.frame_end,
       "fps": scene.render.fps / scene.render.fps_base, "materials": {}, "frames": []}
for name, obj in objects.items():
    if obj.type == "MESH":
        colors = []
        for slot in obj.material_slots:
            nodes = slot.material.node_tree.nodes if slot.material else []
            colors += [list(n.inputs["Base Color"].default_value)[:3] for n in nodes if n.type == "BSDF_PRINCIPLED"]
        out["materials"][name] = colors
for frame in range(scene.frame_start, scene.frame_end + 1):
    scene.frame_set(frame)
    out["frames"].append({name: [list(o.matrix_world.translation), min(o.matrix_world.to_scale()),
                                 not (o.hide_viewport or o.hide_render), list(o.matrix_world.col[2][:3])]
                          for name, o in objects.items()})
json.dump(out, open(sys.argv[2], "w"))
"""


@pytest.fixture(scope="module")
def imported(struck_run, tmp_path_factory):
    """The struck run exported with the defaults (60 fps, grid layout), what Blender made of it."""
    folder = tmp_path_factory.mktemp("blender")
    written = export_usd(struck_run, folder / "run.usdc")
    script, result = folder / "import.py", folder / "blender.json"
    script.write_text(IMPORT_SCRIPT)
    run_blender(script, written.paths[0], result, cwd=folder)
    return written, json.loads(result.read_text())


def simulated_at(time, recorded_time, values):
    """``values`` (frames, 3) recorded at ``recorded_time`` [s], linearly interpolated at ``time``."""
    return np.stack([np.interp(time, recorded_time, values[:, c]) for c in range(3)], -1)


def test_every_variant_keeps_its_arm_on_its_drum(struck_run, imported):
    """Blender's world position of each variant's stick tip, relative to that variant's drum, is the
    simulated tip relative to the simulated drum (interpolated at the 60 fps frame times) within
    0.5 mm at every frame; the variants' drums stand apart on the grid."""
    written, blender = imported
    assert written.fps == DEFAULT_FPS
    assert blender["frame_end"] == written.frame_count - 1
    time = np.arange(written.frame_count) / written.fps
    drums = []
    for i, v in enumerate(written.variants):
        root = written.prims[i]
        tip = np.array([f[f"{root}/Arm/RightStickBody/RightTip"][0] for f in blender["frames"]])
        drum = np.array([f[f"{root}/Drum"][0] for f in blender["frames"]])
        expected = simulated_at(time, struck_run.trajectories["time"], struck_run.trajectories["tip"][v, :, 0])
        error = np.linalg.norm((tip - drum) - (expected - struck_run.drums[v].center), axis=-1)
        assert error.max() < TIP_TOLERANCE, (root, error.max())
        assert np.ptp(tip[:, 2]) > 0.05  # the tip really moves: strokes, not a still pose
        drums.append(drum[0])
    assert np.linalg.norm(drums[0] - drums[1]) > 1.0


def test_strike_markers_show_only_during_their_strike(struck_run, imported):
    """Each strike's marker has non-zero scale (and is not hidden) exactly on the frames from its onset
    to its end, rounded to 60 fps frames, sits at the contact point relative to its drum, and has
    zero scale on every other frame."""
    written, blender = imported
    for i, v in enumerate(written.variants):
        rows = struck_run.strikes[struck_run.strikes["variant"] == v].sort_values("time")
        root = written.prims[i]
        assert len(rows) == 3
        for j, row in enumerate(rows.to_dict("records")):
            name = f"{root}/Strikes/Strike_{j:04d}"
            first = int(round(row["time"] * written.fps))
            last = max(first, int(round((row["time"] + row["duration"]) * written.fps)))
            shown = [k for k, f in enumerate(blender["frames"]) if f[name][1] > 1e-6 and f[name][2]]
            assert shown == list(range(first, last + 1)), (name, row["time"], row["duration"])
            at = blender["frames"][first]
            contact = np.array([row["world_x"], row["world_y"], row["world_z"]]) - struck_run.drums[v].center
            assert np.allclose(np.array(at[name][0]) - at[f"{root}/Drum"][0], contact, atol=1e-6)


BLENDER_DEFAULT_FPS = 24.0
"""The frame rate of a new Blender scene."""


def test_blender_takes_the_frame_range_and_keeps_its_own_frame_rate(imported):
    """The stage authors timeCodesPerSecond = framesPerSecond = 60 and the time codes 0 … K−1. Blender's
    importer (5.0) reads only the start and end time codes: its scene runs over frames 0 … K−1, one
    frame per time code, and keeps its own 24 fps whatever the stage says, which is why the README
    tells a Blender user to set the scene's frame rate (or export with ``--fps 24``). Should Blender start
    reading the stage's rate, this fails and that note goes."""
    written, blender = imported
    assert written.fps == DEFAULT_FPS != BLENDER_DEFAULT_FPS
    assert (blender["frame_start"], blender["frame_end"]) == (0, written.frame_count - 1)
    assert blender["fps"] == BLENDER_DEFAULT_FPS


def test_solids_carry_their_materials(imported):
    """Arm segments, sticks, tips, drum parts and markers each have one material whose base colour
    is the colour the project gives that part."""
    written, blender = imported
    roles = {"UpperArm": "arm", "Forearm": "arm", "Hand": "arm", "RightStick": "stick", "RightTip": "tip",
             "Head": "head", "Shell": "shell", "Rim": "rim"}
    seen = set()
    for name, colors in blender["materials"].items():
        part = name.rsplit("/", 1)[-1]
        role = "marker" if part.startswith("Strike_") else roles[part]
        assert len(colors) == 1, name
        assert np.allclose(colors[0], COLORS[role], atol=1e-6), name
        seen.add(role)
    assert seen == {"arm", "stick", "tip", "head", "shell", "rim", "marker"}


def test_a_played_takes_stage_in_blender_puts_the_kit_and_the_sticks_where_they_were(tmp_path):
    """A played take's stage (export_take_usd of a 2 s clip recorded at 100 Hz, staged at 50 fps so that
    every time code holds a recorded frame) as Blender imports it: every kit piece stands at its centre,
    each plate's normal is scipy's rotation of its recorded tilt (about its rest axes u and v) applied
    to its rest normal on every frame, the struck hi-hat swinging, and both stick tips are at the
    recorded tips on every frame within 0.5 mm."""
    from pathlib import Path

    from warp_percussion.bodies.kit import load_kit
    from warp_percussion.outputs.usd import export_take_usd
    from warp_percussion.pipeline.play import PlayOptions, play, prepare_take
    from warp_percussion.score import read_score

    kit = load_kit("rock")
    clip = read_score(Path(__file__).resolve().parents[2] / "examples" / "groove.mid").clip(0.0, 2.0)
    (result,) = play([prepare_take(clip, kit, name="clip")], kit, PlayOptions(passes=0, motion_rate=100.0))
    stage = export_take_usd(result, kit, tmp_path / "take.usdc", fps=50.0)
    script, out = tmp_path / "import.py", tmp_path / "blender.json"
    script.write_text(IMPORT_SCRIPT)
    run_blender(script, stage, out, cwd=tmp_path)
    blender = json.loads(out.read_text())
    recorded = result.motion["tip"][::2]  # 100 Hz frames at the stage's 50 fps
    assert blender["frame_end"] == len(recorded) - 1
    for piece in kit.pieces:
        assert np.allclose(blender["frames"][0][f"/World/Kit/{piece.name}"][0], piece.drum.center, atol=1e-6)
    tilt = result.motion["tilt"][::2].astype(np.float64)
    for p, piece in enumerate(kit.pieces):
        u, v, n = piece.drum.frame()
        normal = np.array([f[f"/World/Kit/{piece.name}"][3] for f in blender["frames"]])
        expected = Rotation.from_rotvec(tilt[:, p, :1] * u + tilt[:, p, 1:] * v).as_matrix() @ n
        assert np.abs(normal - expected).max() < 1e-5, piece.name
    swing = np.degrees(np.abs(tilt[:, kit.index("hihat")]).max())
    assert swing > 0.1, swing
    for hand, side in ((0, "Right"), (1, "Left")):
        tip = np.array([f[f"/World/Drummer/{side}StickBody/{side}Tip"][0] for f in blender["frames"]])
        assert np.abs(tip - recorded[:, hand]).max() < TIP_TOLERANCE
