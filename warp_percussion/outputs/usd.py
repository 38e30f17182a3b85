"""USD export of a run: a time-sampled stage for DCC tools (Houdini, Blender, Omniverse, usdview).

Stage layout (``upAxis = Z``, ``metersPerUnit = 1``, ``timeCodesPerSecond = framesPerSecond =
fps``, time codes ``0 … frame_count − 1``, default prim ``/World``)::

    /World
      /v0003_stature_1p8           Xform: the variant's grid offset; customData: variant index,
                                   varying parameters; attributes warp_percussion:metrics:*
        /Drum                      Xform at the head frame: Head (Cylinder), Rim (torus Mesh), Shell
        /Arm/<body>                Xform per body with a segment, time-sampled xformOp:transform
          /UpperArm | RightStick   Capsule / Cylinder in the body frame
          /RightTip                Sphere at the stick tip; warp_percussion:contactForce [N], world
        /Paths/RightTip, /Paths/RightReference   BasisCurves of the simulated and reference tip
        /Strikes/Strike_0000       Sphere at the contact point, radius from the peak force,
                                   visible only during the strike's frames; customData: its row
        /Skeleton                  (optional) SkelRoot + Skeleton + SkelAnimation of the joints

Playback frames are resampled from the recording (see :func:`warp_percussion.outputs.shapes.playback`):
with the default ``fps`` (the recording rate) or any rate that divides it, every time code holds
exactly a recorded frame; otherwise positions blend linearly and rotations by normalised linear
interpolation between the two nearest recorded frames.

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
    playback,
    rim_mesh,
    rotation_to_axis,
    strike_frames,
)

USD_SUFFIXES = (".usda", ".usdc", ".usd")
GRID_SPACING = 1.5
"""Distance [m] between neighbouring variants of a grid layout."""
PATH_WIDTH = 0.002
"""Width [m] of the tip-path curves."""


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

    def tip_prim(self, index: int, hand: int = 0) -> str:
        """Prim path of the stick tip of exported variant ``index`` (hand 0 = right, 1 = left)."""
        return f"{self.prims[index]}/Arm/{HAND_NAMES[hand]}StickBody/{HAND_NAMES[hand]}Tip"


def export_usd(result, path, *, variants=None, fps: float | None = None, layout: str = "grid",
               skeleton: bool = False) -> UsdExport:
    """Write a run as a USD stage (``.usda`` text, ``.usdc`` / ``.usd`` binary).

    Args:
        result: A :class:`~warp_percussion.pipeline.run.RunResult` (fresh, or from
            :func:`~warp_percussion.outputs.rundir.load_run`).
        path: Output file. With ``layout="per-variant"``, one file per variant named
            ``<stem>_<variant prim><suffix>``.
        variants: Variant indices, or a selection string (``"0,3,5-9"``, ``"all"``, ``"first:8"``);
            default all.
        fps: Time codes per second [Hz]; default the recording rate.
        layout: ``"grid"`` (all variants in one stage, side by side) or ``"per-variant"``.
        skeleton: Also write a UsdSkel skeleton and a SkelAnimation of the joint rotations.

    Raises:
        UserError: Bad suffix, layout, fps or variant selection.
    """
    from pxr import Sdf

    path = Path(path)
    if path.suffix not in USD_SUFFIXES:
        raise UserError(f"{str(path)!r}: expected a file ending in {', '.join(USD_SUFFIXES)}")
    if layout not in ("grid", "per-variant"):
        raise UserError(f"layout: expected 'grid' or 'per-variant', got {layout!r}")
    if not path.parent.is_dir():
        raise UserError(f"{str(path)!r}: folder {str(path.parent)!r} does not exist")
    chosen = select_variants(variants, result.variant_count)
    frames = playback(result.trajectories["time"], fps)
    params = variant_parameters(result)
    names = variant_names(result, params)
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
        layer = stage.GetRootLayer()
        with Sdf.ChangeBlock():
            for attr_path, values in samples:
                for k in range(frames.frame_count):
                    layer.SetTimeSample(attr_path, float(k), values[k])
        _save(layer, out)
        paths.append(out)
    return UsdExport(paths=paths, variants=chosen, prims=[f"/World/{names[v]}" for v in chosen], offsets=offsets,
                     fps=frames.fps, frame_count=frames.frame_count)


def variant_names(result, params: list[dict] | None = None) -> list[str]:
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


def grid_offsets(count: int, spacing: float = GRID_SPACING) -> np.ndarray:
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
    return stage


def _author_variant(stage, result, v: int, name: str, params: dict, offset, frames: Playback, skeleton: bool,
                    samples: list):
    """Make the prims of variant ``v`` under ``/World/<name>``; queue its time samples in ``samples``."""
    from pxr import Gf, Sdf, UsdGeom, Vt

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

    body_pos = frames.positions(traj["body_pos"][v], axis=0)  # (K, n, 3)
    body_rot = frames.rotations(traj["body_rot"][v], axis=0)  # (K, n, 4)
    poses = body_matrices(body_pos, body_rot)  # (K, n, 4, 4), column-vector convention
    shapes = character_shapes(character)
    stick_bodies = {s.body: HAND_NAMES[s.hand] for s in character.sticks}
    force = traj.get("contact_force")
    for body in sorted({s.body for s in shapes}):
        body_name = f"{stick_bodies[body]}StickBody" if body in stick_bodies else character.joints[body].name
        xform = UsdGeom.Xform.Define(stage, f"/World/{name}/Arm/{body_name}")
        op = xform.AddTransformOp()
        samples.append((op.GetAttr().GetPath(), Vt.Matrix4dArray.FromNumpy(
            np.ascontiguousarray(poses[:, body].transpose(0, 2, 1)))))
        for shape in (s for s in shapes if s.body == body):
            gprim = _author_shape(stage, f"/World/{name}/Arm/{body_name}/{shape.name}", shape)
            if shape.role == "tip" and force is not None:
                attr = gprim.GetPrim().CreateAttribute("warp_percussion:contactForce", Sdf.ValueTypeNames.Vector3f,
                                                       custom=True)
                attr.SetMetadata("documentation", "Force of the drum on the tip [N], world frame")
                resampled = frames.positions(force[v, :, shape.hand], axis=0).astype(np.float32)
                samples.append((attr.GetPath(), Vt.Vec3fArray.FromNumpy(resampled)))

    for h in range(character.hand_count):
        side = HAND_NAMES[character.sticks[h].hand]
        for label, key, color in (("Tip", "tip", "tip_path"), ("Reference", "tip_ref", "reference_path")):
            points = frames.positions(traj[key][v, :, h], axis=0)
            _author_curve(stage, f"/World/{name}/Paths/{side}{label}", points, COLORS[color])

    _author_strikes(stage, f"/World/{name}/Strikes", result.strikes, v, frames)
    if skeleton:
        _author_skeleton(stage, f"/World/{name}/Skeleton", character, body_pos, body_rot, samples)


def _custom_value(value):
    if isinstance(value, (bool, int, float, str)):
        return value
    return json.dumps(value)


def _color(gprim, role_color) -> None:
    from pxr import Gf, Vt

    gprim.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*role_color)]))


def _author_shape(stage, prim_path: str, shape):
    from pxr import Gf, UsdGeom

    r = float(shape.radius)
    if shape.kind == "sphere":
        gprim = UsdGeom.Sphere.Define(stage, prim_path)
        gprim.CreateRadiusAttr(r)
        half = Gf.Vec3f(r, r, r)
    else:
        gprim = (UsdGeom.Capsule if shape.kind == "capsule" else UsdGeom.Cylinder).Define(stage, prim_path)
        gprim.CreateRadiusAttr(r)
        gprim.CreateHeightAttr(float(shape.length))
        gprim.CreateAxisAttr(UsdGeom.Tokens.z)
        cap = r if shape.kind == "capsule" else 0.0
        half = Gf.Vec3f(r, r, 0.5 * shape.length + cap)
    gprim.CreateExtentAttr([-half, half])
    gprim.AddTranslateOp().Set(Gf.Vec3d(*map(float, shape.center)))
    if shape.kind != "sphere":
        x, y, z, w = rotation_to_axis(shape.axis)
        gprim.AddOrientOp().Set(Gf.Quatf(float(w), float(x), float(y), float(z)))
    _color(gprim, COLORS[shape.role])
    return gprim


def _author_drum(stage, prim_path: str, drum) -> None:
    from pxr import Gf, UsdGeom, Vt

    xform = UsdGeom.Xform.Define(stage, prim_path)
    xform.AddTransformOp().Set(Gf.Matrix4d(*drum_pose(drum).T.ravel().tolist()))
    prim = xform.GetPrim()
    prim.SetCustomDataByKey("warp_percussion:preset", drum.name)
    prim.SetCustomDataByKey("warp_percussion:radius", float(drum.radius))
    for key, radius, thickness, z, role in (
            ("Head", drum.radius, HEAD_THICKNESS, -0.5 * HEAD_THICKNESS, "head"),
            ("Shell", SHELL_RADIUS_SCALE * drum.radius, drum.shell_depth, -HEAD_THICKNESS - 0.5 * drum.shell_depth,
             "shell")):
        cylinder = UsdGeom.Cylinder.Define(stage, f"{prim_path}/{key}")
        cylinder.CreateRadiusAttr(radius)
        cylinder.CreateHeightAttr(float(thickness))
        cylinder.CreateAxisAttr(UsdGeom.Tokens.z)
        half = Gf.Vec3f(radius, radius, 0.5 * thickness)
        cylinder.CreateExtentAttr([-half, half])
        cylinder.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, float(z)))
        _color(cylinder, COLORS[role])
    points, quads = rim_mesh(drum)
    rim = UsdGeom.Mesh.Define(stage, f"{prim_path}/Rim")
    rim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    rim.CreateFaceVertexCountsAttr(Vt.IntArray([4] * len(quads)))
    rim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(quads.ravel().astype(np.int32)))
    rim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    rim.CreateExtentAttr([Gf.Vec3f(*points.min(0).tolist()), Gf.Vec3f(*points.max(0).tolist())])
    _color(rim, COLORS["rim"])


def _author_curve(stage, prim_path: str, points: np.ndarray, color) -> None:
    from pxr import Gf, UsdGeom, Vt

    curve = UsdGeom.BasisCurves.Define(stage, prim_path)
    curve.CreateTypeAttr(UsdGeom.Tokens.linear)
    curve.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    curve.CreateCurveVertexCountsAttr(Vt.IntArray([len(points)]))
    curve.CreateWidthsAttr(Vt.FloatArray([PATH_WIDTH]))
    curve.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    pad = 0.5 * PATH_WIDTH
    curve.CreateExtentAttr([Gf.Vec3f(*(points.min(0) - pad).tolist()), Gf.Vec3f(*(points.max(0) + pad).tolist())])
    _color(curve, color)


def _author_strikes(stage, prim_path: str, strikes, v: int, frames: Playback) -> None:
    from pxr import Gf, UsdGeom

    rows = strikes[strikes["variant"] == v].sort_values("time")
    UsdGeom.Scope.Define(stage, prim_path)
    if rows.empty:
        return
    first, last = strike_frames(rows["time"].to_numpy(), rows["duration"].to_numpy(), frames)
    radii = marker_radius(rows["peak_force"].to_numpy())
    for j, (row, k0, k1, r) in enumerate(zip(rows.to_dict("records"), first, last, radii)):
        marker = UsdGeom.Sphere.Define(stage, f"{prim_path}/Strike_{j:04d}")
        marker.CreateRadiusAttr(float(r))
        marker.CreateExtentAttr([Gf.Vec3f(-float(r)), Gf.Vec3f(float(r))])
        marker.AddTranslateOp().Set(Gf.Vec3d(row["world_x"], row["world_y"], row["world_z"]))
        _color(marker, COLORS["marker"])
        visibility = marker.CreateVisibilityAttr()
        if k0 > 0:
            visibility.Set(UsdGeom.Tokens.invisible, 0.0)
        visibility.Set(UsdGeom.Tokens.inherited, float(k0))
        if k1 + 1 < frames.frame_count:
            visibility.Set(UsdGeom.Tokens.invisible, float(k1 + 1))
        marker.GetPrim().SetCustomDataByKey("warp_percussion:strike", {
            k: _custom_value(value.item() if isinstance(value, np.generic) else value) for k, value in row.items()})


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
    """Export ``layer`` to ``out`` atomically (temporary name with the same suffix, then rename)."""
    def export(tmp: str) -> None:
        if not layer.Export(tmp):
            raise UserError(f"{out}: USD could not write the file")

    atomic_write_path(out, export)
