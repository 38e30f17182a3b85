"""USD export of a run: a time-sampled stage for DCC tools (Houdini, Blender, Omniverse, usdview).

Stage layout (``upAxis = Z``, ``metersPerUnit = 1``, ``timeCodesPerSecond = framesPerSecond =
fps`` (default 60), time codes ``0 … frame_count − 1``, default prim ``/World``)::

    /World                         Xform
      /Looks                       Scope: one UsdPreviewSurface Material per colour of
                                   :data:`~warp_percussion.outputs.shapes.COLORS` (arm, stick, drum, markers…)
      /v0003_stature_1p8           Xform: the variant's grid offset; customData: variant index,
                                   varying parameters; attributes warp_percussion:metrics:*
        /Drum                      Xform at the head frame: Head, Rim (torus), Shell (Meshes)
        /Arm                       Scope
          /<body>                  Xform per body with a segment, time-sampled xformOp:transform
            /UpperArm | RightStick capsule / cylinder Mesh in the body frame
            /RightTip              sphere Mesh at the stick tip; warp_percussion:contactForce [N], world
        /Paths                     Scope: RightTip, RightReference BasisCurves (simulated, reference tip)
        /Strikes                   Scope
          /Strike_0000             unit sphere Mesh at the contact point, shown only during the
                                   strike's frames: scaled to its radius (from the peak force) there
                                   and to 0 elsewhere (for importers that ignore visibility, e.g.
                                   Blender's), and animated visibility; customData: its row
        /Skeleton                  (optional) SkelRoot + Skeleton + SkelAnimation of the joints

Every prim is typed (Xform where it carries a transform, Scope for a pure group), so importers keep
each body under its variant; every gprim is bound to its material and also carries ``displayColor``.

Blender's USD importer (5.0) reads the start and end time codes but neither ``timeCodesPerSecond``
nor ``framesPerSecond``: it plays one frame per time code at the scene's own rate (24 fps in a new
scene). For real-time playback set the scene's frame rate to the stage's (Output Properties > Frame
Rate, or ``bpy.context.scene.render.fps = 60``), or export at ``fps=24``
(``tests/outputs/test_usd_blender.py`` checks what Blender does).

Playback frames are resampled from the recording (see :func:`warp_percussion.outputs.shapes.playback`):
at a rate that divides the recording rate every time code holds exactly a recorded frame; otherwise
(the default 60 fps from a 250 Hz recording) positions blend linearly and rotations by normalised
linear interpolation between the two nearest recorded frames.

Speed: the prims are made with the Usd API, then every time sample is written at the Sdf level
(``Sdf.Layer.SetTimeSample`` inside one ``Sdf.ChangeBlock``) from ``Vt`` arrays built in bulk from
NumPy — see ``benchmarks/bench_usd.py``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write_path
from ..core.rotations import quat_conjugate, quat_multiply, quat_to_matrix
from .rundir import select_variants, variant_parameters
from .shapes import (
    COLORS,
    HAND_NAMES,
    HEAD_THICKNESS,
    SHELL_RADIUS_SCALE,
    Playback,
    body_matrices,
    character_shapes,
    drum_pose,
    marker_radius,
    plate_poses,
    playback,
    rim_mesh,
    rotation_to_axis,
    solid_mesh,
    strike_frames,
    take_motion,
    take_strike_table,
)

__all__ = [
    "DEFAULT_FPS",
    "GRID_SPACING",
    "LOOKS",
    "PATH_WIDTH",
    "USD_SUFFIXES",
    "UsdExport",
    "export_take_usd",
    "export_usd",
    "grid_offsets",
    "variant_names",
]

USD_SUFFIXES = (".usda", ".usdc", ".usd")
GRID_SPACING = 1.5
"""Distance [m] between neighbouring variants of a grid layout."""
PATH_WIDTH = 0.002
"""Width [m] of the tip-path curves."""
DEFAULT_FPS = 60.0
"""Default time codes (= frames) per second [Hz] of an exported stage."""
LOOKS = "/World/Looks"
"""Scope holding one material per display colour."""


@dataclass(frozen=True)
class UsdExport:
    """What :func:`export_usd` wrote.

    Attributes:
        paths: The stage file(s): one, or one per variant with ``layout="per-variant"``.
        variants: The exported variant indices.
        prims: Root prim path of each exported variant (in its stage).
        offsets: Grid offset [m] of each exported variant's root, shape (variants, 3).
        fps: Time codes per second.
        frame_count: Number of time codes (0 … frame_count − 1).
    """

    paths: list[Path]
    variants: list[int]
    prims: list[str]
    offsets: np.ndarray
    fps: float
    frame_count: int

    def tip_prim(self, index: int, *, hand: int = 0) -> str:
        """Prim path of the stick tip of exported variant ``index`` (hand 0 = right, 1 = left)."""
        return f"{self.prims[index]}/Arm/{HAND_NAMES[hand]}StickBody/{HAND_NAMES[hand]}Tip"


def export_usd(result, path, *, variants=None, fps: float = DEFAULT_FPS, layout: str = "grid",
               skeleton: bool = False) -> UsdExport:
    """Write a run as a USD stage (``.usda`` text, ``.usdc`` / ``.usd`` binary).

    Args:
        result: A :class:`~warp_percussion.pipeline.run.RunResult` (fresh, or from
            :func:`~warp_percussion.outputs.rundir.load_run`).
        path: Output file. With ``layout="per-variant"``, one file per variant named
            ``<stem>_<variant prim><suffix>``.
        variants: Variant indices, or a selection string (``"0,3,5-9"``, ``"all"``, ``"first:8"``);
            default all.
        fps: Time codes and frames per second [Hz] (default 60); the recording is resampled.
        layout: ``"grid"`` (all variants in one stage, side by side) or ``"per-variant"``.
        skeleton: Also write a UsdSkel skeleton and a SkelAnimation of the joint rotations.

    Raises:
        UserError: Bad suffix, layout, fps or variant selection.
    """
    path = Path(path)
    if path.suffix not in USD_SUFFIXES:
        raise UserError(f"{str(path)!r}: expected a file ending in {', '.join(USD_SUFFIXES)}")
    if layout not in ("grid", "per-variant"):
        raise UserError(f"layout: expected 'grid' or 'per-variant', got {layout!r}")
    if not path.parent.is_dir():
        raise UserError(f"{str(path)!r}: folder {str(path.parent)!r} does not exist")
    chosen = select_variants(variants, result.variant_count)
    frames = playback(result.trajectories["time"], fps=DEFAULT_FPS if fps is None else fps)
    params = variant_parameters(result)
    names = variant_names(result, params=params)
    offsets = grid_offsets(len(chosen)) if layout == "grid" else np.zeros((len(chosen), 3))
    groups = [list(range(len(chosen)))] if layout == "grid" else [[i] for i in range(len(chosen))]
    paths = []
    for group in groups:
        out = path if layout == "grid" else path.with_name(f"{path.stem}_{names[chosen[group[0]]]}{path.suffix}")
        stage = _new_stage(frames)
        samples: list[tuple] = []
        for i in group:
            v = chosen[i]
            _author_variant(stage, result, v, names[v], params[v], offsets[i], frames, skeleton, samples)
        _save(_sampled_layer(stage, samples, frames.frame_count), out)
        paths.append(out)
    return UsdExport(paths=paths, variants=chosen, prims=[f"/World/{names[v]}" for v in chosen], offsets=offsets,
                     fps=frames.fps, frame_count=frames.frame_count)


def variant_names(result, *, params: list[dict] | None = None) -> list[str]:
    """Prim name of each variant: ``v<index>`` plus up to three of the settings that vary across
    the run (``params``, default :func:`~warp_percussion.outputs.rundir.variant_parameters`), e.g.
    ``v0003_stature_1p8_ks_600``."""
    width = max(4, len(str(result.variant_count - 1)))
    names = []
    for v, varying in enumerate(variant_parameters(result) if params is None else params):
        parts = [f"v{v:0{width}d}"]
        for key, value in list(varying.items())[:3]:
            text = json.dumps(value) if isinstance(value, (list, dict)) else f"{value:g}" if isinstance(
                value, float) else str(value)
            parts.append(f"{key.split('.')[-1]}_{text}")
        name = re.sub(r"[^A-Za-z0-9_]", "_", "_".join(parts).replace(".", "p").replace("-", "m"))
        names.append(re.sub(r"_+", "_", name).strip("_")[:80])
    return names


def grid_offsets(count: int, *, spacing: float = GRID_SPACING) -> np.ndarray:
    """Offsets [m] of ``count`` variants on a near-square grid: columns along −y, rows along +x."""
    columns = max(1, math.ceil(math.sqrt(count)))
    index = np.arange(count)
    return np.stack([(index // columns) * spacing, -(index % columns) * spacing, np.zeros(count)], -1)


def _new_stage(frames: Playback):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(frames.fps)
    stage.SetFramesPerSecond(frames.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(frames.frame_count - 1)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    stage.GetRootLayer().documentation = "warp-percussion run: z up, metres, seconds; see warp_percussion.outputs.usd"
    _author_materials(stage)
    return stage


def _author_materials(stage) -> None:
    """One UsdPreviewSurface material per display colour under :data:`LOOKS`, named by its role."""
    from pxr import Gf, Sdf, UsdGeom, UsdShade

    UsdGeom.Scope.Define(stage, LOOKS)
    for role, color in COLORS.items():
        material = UsdShade.Material.Define(stage, _material_path(role))
        shader = UsdShade.Shader.Define(stage, f"{_material_path(role)}/PreviewSurface")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.5)
        material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")


def _material_path(role: str) -> str:
    return f"{LOOKS}/{''.join(part.capitalize() for part in role.split('_'))}"


def _author_variant(stage, result, v: int, name: str, params: dict, offset, frames: Playback, skeleton: bool,
                    samples: list):
    """Make the prims of variant ``v`` under ``/World/<name>``; queue its time samples in ``samples``."""
    from pxr import Gf, Sdf, UsdGeom

    traj = result.trajectories
    character = result.characters[v]
    root = UsdGeom.Xform.Define(stage, f"/World/{name}")
    root.AddTranslateOp().Set(Gf.Vec3d(*map(float, offset)))
    prim = root.GetPrim()
    prim.SetCustomDataByKey("warp_percussion:variant", v)
    if params:
        prim.SetCustomDataByKey("warp_percussion:parameters", {k: _custom_value(x) for k, x in params.items()})
    for key, values in result.metrics.items():
        value = np.asarray(values)[v]
        type_name = Sdf.ValueTypeNames.Bool if value.dtype == bool else (
            Sdf.ValueTypeNames.Int if np.issubdtype(value.dtype, np.integer) else Sdf.ValueTypeNames.Double)
        prim.CreateAttribute(f"warp_percussion:metrics:{key}", type_name, custom=True).Set(value.item())

    _author_drum(stage, f"/World/{name}/Drum", result.drums[v])
    for group in ("Arm", "Paths"):
        UsdGeom.Scope.Define(stage, f"/World/{name}/{group}")

    body_pos = frames.positions(traj["body_pos"][v], axis=0)  # (K, n, 3)
    body_rot = frames.rotations(traj["body_rot"][v], axis=0)  # (K, n, 4)
    force = traj.get("contact_force")
    _author_bodies(stage, f"/World/{name}/Arm", character, body_pos, body_rot, samples,
                   None if force is None else frames.positions(force[v], axis=0))

    for h in range(character.hand_count):
        side = HAND_NAMES[character.sticks[h].hand]
        for label, key, color in (("Tip", "tip", "tip_path"), ("Reference", "tip_ref", "reference_path")):
            points = frames.positions(traj[key][v, :, h], axis=0)
            _author_curve(stage, f"/World/{name}/Paths/{side}{label}", points, color)

    _author_strikes(stage, f"/World/{name}/Strikes", result.strikes, v, frames)
    if skeleton:
        _author_skeleton(stage, f"/World/{name}/Skeleton", character, body_pos, body_rot, samples)


def _author_bodies(stage, prim_path: str, character, body_pos, body_rot, samples: list, force=None) -> None:
    """Every body of ``character`` with its shapes under ``prim_path``, its pose at each frame queued in
    ``samples`` from positions (K, n, 3) and quaternions (K, n, 4); ``force`` (K, hands, 3) [N] the
    contact force on each stick tip, where known."""
    from pxr import Sdf, UsdGeom, Vt

    poses = body_matrices(body_pos, body_rot)  # (K, n, 4, 4), column-vector convention
    shapes = character_shapes(character)
    stick_bodies = {s.body: HAND_NAMES[s.hand] if s.hand < len(HAND_NAMES) else f"Hand{s.hand}"
                    for s in character.sticks}
    for body in sorted({s.body for s in shapes}):
        body_name = f"{stick_bodies[body]}StickBody" if body in stick_bodies else character.joints[body].name
        xform = UsdGeom.Xform.Define(stage, f"{prim_path}/{body_name}")
        op = xform.AddTransformOp()
        samples.append((op.GetAttr().GetPath(), Vt.Matrix4dArray.FromNumpy(
            np.ascontiguousarray(poses[:, body].transpose(0, 2, 1)))))
        for shape in (s for s in shapes if s.body == body):
            gprim = _author_shape(stage, f"{prim_path}/{body_name}/{shape.name}", shape)
            if shape.role == "tip" and force is not None:
                attr = gprim.GetPrim().CreateAttribute("warp_percussion:contactForce", Sdf.ValueTypeNames.Vector3f,
                                                       custom=True)
                attr.SetMetadata("documentation", "Force of the drum on the tip [N], world frame")
                samples.append((attr.GetPath(), Vt.Vec3fArray.FromNumpy(force[:, shape.hand].astype(np.float32))))


def export_take_usd(result, kit, path, *, fps: float = DEFAULT_FPS) -> Path:
    """Write a played take (:class:`~warp_percussion.pipeline.play.TakeResult` with its motion) as a
    USD stage: ``/World/Kit/<piece>`` (each piece's head or plate, rim and shell; a plate's
    ``xformOp:transform`` time-sampled with its recorded tilt, :func:`~.shapes.plate_poses`), ``/World/Drummer``
    (every body, time-sampled), ``/World/Strikes`` (a marker per strike, shown during its contact).

    Raises:
        UserError: Bad suffix, or a take played without its motion recorded.
    """
    from pxr import UsdGeom, Vt

    path = Path(path)
    if path.suffix not in USD_SUFFIXES:
        raise UserError(f"{str(path)!r}: expected a file ending in {', '.join(USD_SUFFIXES)}")
    m = take_motion(result, "USD stage")
    frames = playback(m["time"], fps=fps)
    stage = _new_stage(frames)
    UsdGeom.Scope.Define(stage, "/World/Kit")
    samples: list[tuple] = []
    tilt = frames.positions(m["tilt"], axis=0)  # (K, pieces, 2) [rad]
    for p, piece in enumerate(kit.pieces):
        op = _author_drum(stage, f"/World/Kit/{piece.name}", piece.drum)
        if piece.drum.plate_inertia > 0.0:  # a plate swinging on its stand
            samples.append((op.GetAttr().GetPath(), Vt.Matrix4dArray.FromNumpy(
                np.ascontiguousarray(plate_poses(piece.drum, tilt[:, p]).transpose(0, 2, 1)))))
    UsdGeom.Scope.Define(stage, "/World/Drummer")
    _author_bodies(stage, "/World/Drummer", kit.character, frames.positions(m["body_pos"], axis=0),
                   frames.rotations(m["body_rot"], axis=0), samples)
    _author_strikes(stage, "/World/Strikes", take_strike_table(result), 0, frames)
    _save(_sampled_layer(stage, samples, frames.frame_count), path)
    return path


def _sampled_layer(stage, samples: list, frame_count: int):
    """The stage's root layer with the queued ``samples`` ((attribute path, values per frame)) written
    at the Sdf level in one change block."""
    from pxr import Sdf

    layer = stage.GetRootLayer()
    with Sdf.ChangeBlock():
        for attr_path, values in samples:
            for k in range(frame_count):
                layer.SetTimeSample(attr_path, float(k), values[k])
    return layer


def _custom_value(value):
    if isinstance(value, (bool, int, float, str)):
        return value
    return json.dumps(value)


def _color(gprim, role: str) -> None:
    """Give ``gprim`` the colour of ``role`` (a key of COLORS): bind its material, set displayColor."""
    from pxr import Gf, UsdShade, Vt

    gprim.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*COLORS[role])]))
    UsdShade.MaterialBindingAPI.Apply(gprim.GetPrim()).Bind(
        UsdShade.Material.Get(gprim.GetPrim().GetStage(), _material_path(role)))


def _author_mesh(stage, prim_path: str, points: np.ndarray, counts: np.ndarray, indices: np.ndarray, role: str):
    """A polygon Mesh (no subdivision) of ``points`` (P, 3) [m] with the colour of ``role``."""
    from pxr import Gf, UsdGeom, Vt

    mesh = UsdGeom.Mesh.Define(stage, prim_path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(points, np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(counts, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(indices, np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr([Gf.Vec3f(*points.min(0).tolist()), Gf.Vec3f(*points.max(0).tolist())])
    _color(mesh, role)
    return mesh


def _author_shape(stage, prim_path: str, shape):
    """A body's solid as a Mesh placed in the body frame (translate, then orient +z onto its axis)."""
    from pxr import Gf

    mesh = _author_mesh(stage, prim_path, *solid_mesh(shape.kind, float(shape.radius), length=float(shape.length)),
                        shape.role)
    mesh.AddTranslateOp().Set(Gf.Vec3d(*map(float, shape.center)))
    if shape.kind != "sphere":
        x, y, z, w = rotation_to_axis(shape.axis)
        mesh.AddOrientOp().Set(Gf.Quatf(float(w), float(x), float(y), float(z)))
    return mesh


def _author_drum(stage, prim_path: str, drum):
    """The drum's Xform at its head frame with its Head, Shell and Rim; returns its transform op."""
    from pxr import Gf, UsdGeom

    xform = UsdGeom.Xform.Define(stage, prim_path)
    op = xform.AddTransformOp()
    op.Set(Gf.Matrix4d(*drum_pose(drum).T.ravel().tolist()))
    prim = xform.GetPrim()
    prim.SetCustomDataByKey("warp_percussion:preset", drum.name)
    prim.SetCustomDataByKey("warp_percussion:radius", float(drum.radius))
    for key, radius, thickness, z, role in (
            ("Head", drum.radius, HEAD_THICKNESS, -0.5 * HEAD_THICKNESS, "head"),
            ("Shell", SHELL_RADIUS_SCALE * drum.radius, drum.shell_depth, -HEAD_THICKNESS - 0.5 * drum.shell_depth,
             "shell")):
        cylinder = _author_mesh(stage, f"{prim_path}/{key}", *solid_mesh("cylinder", radius, length=thickness, segments=48), role)
        cylinder.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, float(z)))
    points, quads = rim_mesh(drum)
    _author_mesh(stage, f"{prim_path}/Rim", points, np.full(len(quads), 4), quads.ravel(), "rim")
    return op


def _author_curve(stage, prim_path: str, points: np.ndarray, role: str) -> None:
    from pxr import Gf, UsdGeom, Vt

    curve = UsdGeom.BasisCurves.Define(stage, prim_path)
    curve.CreateTypeAttr(UsdGeom.Tokens.linear)
    curve.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    curve.CreateCurveVertexCountsAttr(Vt.IntArray([len(points)]))
    curve.CreateWidthsAttr(Vt.FloatArray([PATH_WIDTH]))
    curve.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    pad = 0.5 * PATH_WIDTH
    curve.CreateExtentAttr([Gf.Vec3f(*(points.min(0) - pad).tolist()), Gf.Vec3f(*(points.max(0) + pad).tolist())])
    _color(curve, role)


def _author_strikes(stage, prim_path: str, strikes, v: int, frames: Playback) -> None:
    from pxr import Gf, UsdGeom

    rows = strikes[strikes["variant"] == v].sort_values("time")
    UsdGeom.Scope.Define(stage, prim_path)
    if rows.empty:
        return
    first, last = strike_frames(rows["time"].to_numpy(), rows["duration"].to_numpy(), frames)
    radii = marker_radius(rows["peak_force"].to_numpy())
    for j, (row, k0, k1, r) in enumerate(zip(rows.to_dict("records"), first, last, radii)):
        marker = _author_mesh(stage, f"{prim_path}/Strike_{j:04d}", *solid_mesh("sphere", 1.0, segments=16, rings=8),
                              "marker")
        marker.AddTranslateOp().Set(Gf.Vec3d(row["world_x"], row["world_y"], row["world_z"]))
        scale = marker.AddScaleOp()  # the radius while shown, else 0
        visibility = marker.CreateVisibilityAttr()
        for k, shown in _visibility_keys(k0, k1, frames.frame_count):
            scale.Set(Gf.Vec3f(float(r) if shown else 0.0), float(k))
            visibility.Set(UsdGeom.Tokens.inherited if shown else UsdGeom.Tokens.invisible, float(k))
        marker.GetPrim().SetCustomDataByKey("warp_percussion:strike", {
            k: _custom_value(value.item() if isinstance(value, np.generic) else value) for k, value in row.items()})


def _visibility_keys(first: int, last: int, frame_count: int) -> list[tuple[int, bool]]:
    """Keys (time code, shown) that show a marker on frames ``first … last`` only: hidden on the
    frame before and after (so a linearly interpolated scale is 0 there) and at both ends."""
    keys = [(0, False), (first - 1, False), (first, True), (last, True), (last + 1, False), (frame_count - 1, False)]
    return sorted({k: shown for k, shown in keys if 0 <= k < frame_count and (shown or not first <= k <= last)}.items())


def _author_skeleton(stage, prim_path: str, character, body_pos, body_rot, samples: list) -> None:
    """A SkelRoot with a Skeleton of the joint tree and a SkelAnimation of its local transforms."""
    from pxr import Gf, UsdSkel, Vt

    parents = [j.parent for j in character.joints]
    joints = []
    for i, j in enumerate(character.joints):
        joints.append(j.name if parents[i] < 0 else f"{joints[parents[i]]}/{j.name}")
    parent_pos = np.where(np.array(parents)[None, :, None] >= 0, body_pos[:, np.maximum(parents, 0)], 0.0)
    parent_rot = np.where(np.array(parents)[None, :, None] >= 0, body_rot[:, np.maximum(parents, 0)],
                          np.array([0.0, 0.0, 0.0, 1.0]))
    local_rot = quat_multiply(quat_conjugate(parent_rot), body_rot)  # (K, n, 4)
    local_pos = np.einsum("knji,knj->kni", quat_to_matrix(parent_rot), body_pos - parent_pos)

    root = UsdSkel.Root.Define(stage, prim_path)
    skel = UsdSkel.Skeleton.Define(stage, f"{prim_path}/Joints")
    skel.CreateJointsAttr(joints)
    world = body_matrices(body_pos[0], body_rot[0]).transpose(0, 2, 1)
    local = body_matrices(local_pos[0], local_rot[0]).transpose(0, 2, 1)
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(world)))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(local)))
    anim = UsdSkel.Animation.Define(stage, f"{prim_path}/Animation")
    anim.CreateJointsAttr(joints)
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * len(joints)))
    rotations = anim.CreateRotationsAttr()
    translations = anim.CreateTranslationsAttr()
    binding = UsdSkel.BindingAPI.Apply(skel.GetPrim())
    binding.CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    root.GetPrim().SetCustomDataByKey("warp_percussion:note", "joint transforms relative to the parent body")
    k = local_rot.shape[0]
    samples.append((rotations.GetPath(), [Vt.QuatfArray.FromNumpy(np.ascontiguousarray(local_rot[i], np.float32))
                                          for i in range(k)]))
    samples.append((translations.GetPath(), [Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(local_pos[i], np.float32))
                                             for i in range(k)]))


def _save(layer, out: Path) -> None:
    """Export ``layer`` to ``out`` atomically (temporary name with the same suffix, then rename); a
    failed write (a full disk: pxr raises one error per buffer it could not flush) is one
    :class:`UserError` naming ``out`` and the file system's reason."""
    from pxr import Tf

    def export(tmp: str) -> None:
        try:
            written = layer.Export(tmp)
        except Tf.ErrorException as exc:
            reason = re.search(r"Error occurred writing file: ([^'\n]+)", str(exc))
            raise UserError(f"{out}: USD could not write the file: {reason.group(1) if reason else 'write failed'}; "
                            "free some space or choose another --out") from None
        if not written:
            raise UserError(f"{out}: USD could not write the file")

    atomic_write_path(out, export)
