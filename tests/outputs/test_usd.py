"""USD export of a real run: a valid stage whose time-sampled prims reproduce the simulation."""

import json

import numpy as np
import pytest

from warp_percussion.cli.main import main
from warp_percussion.core.errors import UserError
from warp_percussion.outputs.rundir import load_run, select_variants
from warp_percussion.outputs.usd import export_usd

pxr = pytest.importorskip("pxr")
from pxr import Usd, UsdGeom, UsdSkel  # noqa: E402

TIP_TOLERANCE = 1.0e-4
"""Largest allowed distance [m] between the stage's tip prim and the simulated tip (0.1 mm)."""


def validation_errors(path) -> list[str]:
    """Errors of USD's compliance checks on the stage at ``path``: ``UsdUtils.ComplianceChecker``
    where this USD has it, else the validators that replaced it (``UsdValidation``, all but the
    usdz-package ones)."""
    from pxr import UsdUtils

    if hasattr(UsdUtils, "ComplianceChecker"):
        checker = UsdUtils.ComplianceChecker()
        checker.CheckCompliance(str(path))
        return list(checker.GetErrors()) + list(checker.GetFailedChecks())
    from pxr import UsdValidation

    registry = UsdValidation.ValidationRegistry()
    validators = [v for v in registry.GetOrLoadAllValidators()
                  if "UsdzValidators" not in v.GetMetadata().GetKeywords()]
    assert len(validators) > 10
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]


@pytest.fixture(scope="module")
def exported(struck_run, tmp_path_factory):
    """The struck run exported once at its recording rate with a skeleton, and the opened stage."""
    path = tmp_path_factory.mktemp("usd") / "run.usda"
    written = export_usd(struck_run, path, fps=struck_run.info["record_rate"], skeleton=True)
    return written, Usd.Stage.Open(str(path))


def test_stage_passes_compliance_checks(exported):
    """USD's own checks find no error in the exported stage (metadata, schemas, skel bindings)."""
    written, _ = exported
    assert validation_errors(written.paths[0]) == []


def test_stage_metadata_time_codes_and_variant_count(struck_run, exported):
    """Z up, metres, a default prim, one time code per recorded frame at the recording rate, and one
    root prim per variant carrying its metrics."""
    written, stage = exported
    frames = struck_run.trajectories["time"].shape[0]
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert stage.GetTimeCodesPerSecond() == pytest.approx(struck_run.info["record_rate"])
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, frames - 1)
    assert written.frame_count == frames
    roots = [p for p in stage.GetPrimAtPath("/World").GetChildren() if p.GetName() != "Looks"]
    assert [p.GetPath().pathString for p in roots] == written.prims
    assert len(roots) == struck_run.variant_count
    for v, prim in enumerate(roots):
        assert prim.GetCustomDataByKey("warp_percussion:variant") == v
        rms = prim.GetAttribute("warp_percussion:metrics:tip_rms_error").Get()
        assert rms == pytest.approx(struck_run.metrics["tip_rms_error"][v])
    body = stage.GetPrimAtPath(f"{written.prims[0]}/Arm/RightStickBody").GetAttribute("xformOp:transform")
    assert body.GetTimeSamples() == list(range(frames))


def test_tip_prim_follows_the_simulated_tip(struck_run, exported):
    """XformCache world position of the stick-tip prim, minus the variant's grid offset read from
    the stage, equals the simulated tip at every time code within 0.1 mm."""
    written, stage = exported
    cache = UsdGeom.XformCache()
    tip = struck_run.trajectories["tip"]
    worst = 0.0
    for i, v in enumerate(written.variants):
        prim = stage.GetPrimAtPath(written.tip_prim(i))
        root = stage.GetPrimAtPath(written.prims[i])
        assert prim.IsA(UsdGeom.Mesh)
        for k in range(written.frame_count):
            cache.SetTime(Usd.TimeCode(k))
            world = np.array(cache.GetLocalToWorldTransform(prim).ExtractTranslation())
            offset = np.array(cache.GetLocalToWorldTransform(root).ExtractTranslation())
            worst = max(worst, float(np.linalg.norm(world - offset - tip[v, k, 0])))
    assert worst < TIP_TOLERANCE


def test_resampled_stage_picks_the_recorded_frames(struck_run, tmp_path):
    """At 50 fps (a fifth of the 250 Hz recording) time code k holds recorded frame 5k exactly, and
    the stage lasts as long as the run."""
    written = export_usd(struck_run, tmp_path / "run50.usdc", fps=50.0, variants="1")
    stage = Usd.Stage.Open(str(written.paths[0]))
    step = int(round(struck_run.info["record_rate"] / 50.0))
    frames = struck_run.trajectories["time"].shape[0]
    assert written.frame_count == (frames - 1) // step + 1
    assert stage.GetEndTimeCode() / 50.0 == pytest.approx(struck_run.trajectories["time"][-1], abs=1 / 50)
    cache = UsdGeom.XformCache()
    prim = stage.GetPrimAtPath(written.tip_prim(0))
    for k in range(written.frame_count):
        cache.SetTime(Usd.TimeCode(k))
        world = np.array(cache.GetLocalToWorldTransform(prim).ExtractTranslation()) - written.offsets[0]
        assert np.linalg.norm(world - struck_run.trajectories["tip"][1, step * k, 0]) < TIP_TOLERANCE


def test_default_stage_is_60_fps_with_typed_prims_and_bound_materials(struck_run, tmp_path):
    """By default time codes and frames run at 60 per second over the run's duration; every prim is
    typed (no untyped group for an importer to drop) and every mesh is bound to a UsdPreviewSurface
    material of its display colour."""
    from pxr import UsdShade

    written = export_usd(struck_run, tmp_path / "run.usdc", variants="0")
    stage = Usd.Stage.Open(str(written.paths[0]))
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 60.0
    assert stage.GetEndTimeCode() == written.frame_count - 1 == round(struck_run.trajectories["time"][-1] * 60)
    meshes = 0
    for prim in stage.Traverse():
        assert prim.GetTypeName(), prim.GetPath()
        if prim.IsA(UsdGeom.Mesh):
            material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
            shader = material.ComputeSurfaceSource()[0]
            assert shader.GetIdAttr().Get() == "UsdPreviewSurface"
            assert shader.GetInput("diffuseColor").Get() == UsdGeom.Gprim(prim).GetDisplayColorAttr().Get()[0]
            meshes += 1
    assert meshes == 3 + 3 + 2 + 3  # arm segments, drum head/shell/rim, stick and tip, one marker per strike


def test_strike_markers_visible_exactly_at_strike_frames(struck_run, exported):
    """Each strike's marker sits at its contact point, grows with its peak force and is visible on
    the time codes from its onset to its end (rounded to frames) and on no other."""
    written, stage = exported
    fps = written.fps
    for i, v in enumerate(written.variants):
        rows = struck_run.strikes[struck_run.strikes["variant"] == v].sort_values("time")
        markers = stage.GetPrimAtPath(f"{written.prims[i]}/Strikes").GetChildren()
        assert len(markers) == len(rows) > 0
        radii = []
        for marker, row in zip(markers, rows.to_dict("records")):
            sphere = UsdGeom.Mesh(marker)
            first = int(round(row["time"] * fps))
            position = np.array(sphere.ComputeLocalToWorldTransform(first).ExtractTranslation()) - written.offsets[i]
            assert np.allclose(position, [row["world_x"], row["world_y"], row["world_z"]], atol=1e-9)
            scale = sphere.ComputeLocalToWorldTransform(first).ExtractRotationMatrix().GetRow(0).GetLength()
            radii.append((row["peak_force"], scale * sphere.GetExtentAttr().Get()[1][0]))  # world radius [m]
            last = max(first, int(round((row["time"] + row["duration"]) * fps)))
            visible = [k for k in range(written.frame_count)
                       if sphere.ComputeVisibility(Usd.TimeCode(k)) != UsdGeom.Tokens.invisible]
            scaled = [k for k in range(written.frame_count)
                      if sphere.ComputeLocalToWorldTransform(k).ExtractRotationMatrix().GetDeterminant() > 1e-12]
            assert visible == scaled == list(range(first, min(last, written.frame_count - 1) + 1))
        radii.sort()
        assert all(a[1] < b[1] for a, b in zip(radii, radii[1:]) if a[0] < b[0])


def test_contact_force_is_a_time_sampled_tip_attribute(struck_run, exported):
    """The tip prim carries the recorded contact force [N] as a time-sampled vector."""
    written, stage = exported
    attr = stage.GetPrimAtPath(written.tip_prim(0)).GetAttribute("warp_percussion:contactForce")
    assert attr.GetNumTimeSamples() == written.frame_count
    force = struck_run.trajectories["contact_force"][written.variants[0], :, 0]
    for k in (0, written.frame_count // 2, written.frame_count - 1):
        assert np.allclose(np.array(attr.Get(k)), force[k], atol=1e-4 + 1e-6 * np.abs(force[k]).max())


def test_skeleton_animation_reproduces_the_body_poses(struck_run, exported):
    """UsdSkel, composing the SkelAnimation's local joint transforms down the tree, puts every
    joint at the simulated body origin (an independent evaluation of the exported rotations)."""
    written, stage = exported
    cache = UsdSkel.Cache()
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(f"{written.prims[0]}/Skeleton/Joints"))
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath(f"{written.prims[0]}/Skeleton")), Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(skel)
    body_pos = struck_run.trajectories["body_pos"][written.variants[0]]
    for k in (0, written.frame_count // 3, written.frame_count - 1):
        transforms = query.ComputeJointSkelTransforms(Usd.TimeCode(k))
        positions = np.array([m.ExtractTranslation() for m in transforms])
        assert np.abs(positions - body_pos[k]).max() < TIP_TOLERANCE


def test_run_folder_round_trip_and_errors(struck_run, tmp_path):
    """A saved run reads back with the same arrays, strikes and metrics; a missing folder, a missing
    file or a damaged summary is a UserError naming it."""
    folder = struck_run.save(tmp_path / "run")
    loaded = load_run(folder)
    for key in ("time", "tip", "body_pos", "body_rot"):
        assert np.array_equal(loaded.trajectories[key], struck_run.trajectories[key])
    assert len(loaded.strikes) == len(struck_run.strikes)
    assert np.allclose(loaded.metrics["tip_rms_error"], struck_run.metrics["tip_rms_error"])
    assert np.allclose(loaded.drums[0].center, struck_run.drums[0].center)
    with pytest.raises(UserError, match="does not exist"):
        load_run(tmp_path / "nowhere")
    (folder / "strikes.parquet").unlink()
    with pytest.raises(UserError, match="strikes.parquet"):
        load_run(folder)
    (folder / "summary.json").write_text(json.dumps({"variants": 2}))
    with pytest.raises(UserError, match="summary.json.*settings"):
        load_run(folder)


def test_select_variants():
    """Selections: lists and ranges in the order given, all, first:N, sequences of indices; bad ones
    say what is expected."""
    assert select_variants("0,3,5-7,3", 10) == [0, 3, 5, 6, 7]
    assert select_variants((4, 1, 4), 10) == [4, 1]
    for bad in ([], [10], [-1]):
        with pytest.raises(UserError, match=r"variants \[.*expected one or more indices in 0-9"):
            select_variants(bad, 10)
    assert select_variants("all", 3) == [0, 1, 2]
    assert select_variants("first:8", 3) == [0, 1, 2]
    assert select_variants(None, 2) == [0, 1]
    for bad in ("12", "3-1", "a", "first:0", "1,,2"):
        with pytest.raises(UserError, match="--variants"):
            select_variants(bad, 10)


def test_cli_export_usd(struck_run, tmp_path, capsys):
    """`export-usd` writes the selected variants, one stage per variant when asked; bad input
    exits 2 with one line."""
    folder = struck_run.save(tmp_path / "run")
    assert main(["--quiet", "export-usd", str(folder), "--out", str(tmp_path / "a.usd"), "--layout", "per-variant",
                 "--fps", "50"]) == 0
    assert "2 of 2 variant(s)" in capsys.readouterr().out
    files = sorted(tmp_path.glob("a_v*.usd"))
    assert len(files) == 2
    stage = Usd.Stage.Open(str(files[1]))
    assert [p.GetName() for p in stage.GetPrimAtPath("/World").GetChildren()] == ["Looks", files[1].stem[2:]]
    assert main(["--quiet", "export-usd", str(folder), "--out", str(tmp_path / "b.usda"), "--variants", "5"]) == 2
    assert "--variants" in capsys.readouterr().err
    assert not (tmp_path / "b.usda").exists()
