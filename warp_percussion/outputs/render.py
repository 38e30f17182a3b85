"""pyvista renders of a run: a still (PNG, JPEG, BMP, TIFF) or an animation (MP4, GIF) of the arm, stick and drum,
with the simulated and reference stick-tip paths and the strike markers; several variants side by
side in a grid of views; an interactive window where a display exists.

Headless machines: with no ``DISPLAY``, VTK is told to use its EGL render window
(``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow``), which the PyPI ``vtk`` wheel has built in and
which needs only Mesa's EGL and DRI libraries (Debian: ``libegl1 libgl1-mesa-dri``). If EGL
cannot start, an X virtual frame buffer (``xvfb``) is used where it is installed.

In a still, every strike of the run is marked; in an animation a marker appears at its strike's
onset and stays. Colours are :data:`warp_percussion.outputs.shapes.COLORS`; the camera is
:func:`camera_for`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write_path
from .rundir import select_variants
from .shapes import (
    COLORS,
    HEAD_THICKNESS,
    SHELL_RADIUS_SCALE,
    body_matrices,
    character_shapes,
    drum_pose,
    marker_radius,
    plate_poses,
    playback,
    playback_at,
    rim_mesh,
    take_motion,
    take_strike_table,
)

__all__ = [
    "ANIMATION_SUFFIXES",
    "BACKGROUND",
    "Camera",
    "DEFAULT_ANIMATION_FPS",
    "LEGEND",
    "STILL_FORMATS",
    "STILL_SUFFIXES",
    "VIEW_ANGLE",
    "VIEW_DIRECTION",
    "camera_for",
    "render",
    "render_take",
]

STILL_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".bmp": "BMP", ".tif": "TIFF", ".tiff": "TIFF"}
"""Pillow's format of each still suffix (the images pyvista's ``Plotter.screenshot`` writes), in any case."""
STILL_SUFFIXES = tuple(STILL_FORMATS)
ANIMATION_SUFFIXES = (".mp4", ".gif")
LEGEND = (("simulated tip", "tip_path", "line"), ("reference tip", "reference_path", "line"),
          ("strike", "marker", "circle"))
"""Legend entries of every view: label, colour role (:data:`~warp_percussion.outputs.shapes.COLORS`), face."""
BACKGROUND = (0.12, 0.13, 0.16)
"""Background colour (dark blue-grey)."""
DEFAULT_ANIMATION_FPS = 30.0
"""Frames per second of an animation when none is given."""
VIEW_DIRECTION = np.array([0.35, -1.8, 0.9])
"""Direction from the scene's centre to the camera: from the player's right, front and above."""
VIEW_ANGLE = 30.0
"""Vertical field of view [deg]."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``position``, ``focal_point``, ``view_up`` [m] (3,) and the vertical
    ``view_angle`` [deg]."""

    position: np.ndarray
    focal_point: np.ndarray
    view_up: np.ndarray
    view_angle: float = VIEW_ANGLE


def _pieces(drums) -> tuple:
    """A variant's drum, or its kit's pieces, as a tuple."""
    return drums if isinstance(drums, tuple) else (drums,)


def camera_for(result, variant: int, *, aspect: float = 4 / 3) -> Camera:
    """A camera that sees the shoulder, the drum (or every piece of a kit) and the whole tip path of ``variant``."""
    tip = result.trajectories["tip"][variant].reshape(-1, 3)
    points = np.vstack([result.characters[variant].root_position[None], tip] + [
        np.vstack([drum.center + drum.radius * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]),
                   drum.center - drum.shell_depth * drum.normal]) for drum in _pieces(result.drums[variant])])
    center = 0.5 * (points.min(0) + points.max(0))
    radius = max(np.linalg.norm(points - center, axis=1).max(), 0.2)
    half = math.radians(VIEW_ANGLE) / 2
    distance = 1.1 * radius / math.sin(half * min(1.0, aspect))
    direction = VIEW_DIRECTION / np.linalg.norm(VIEW_DIRECTION)
    return Camera(position=center + distance * direction, focal_point=center, view_up=np.array([0.0, 0.0, 1.0]))


def render(result, path=None, *, variants=None, time: float | None = None, fps: float | None = None,
           size: tuple[int, int] = (960, 720)) -> Path | None:
    """Render a run to ``path``: one frame (``.png``, ``.jpg``, ... :data:`STILL_SUFFIXES`) or an
    animation (``.mp4``, ``.gif``). Every view has a legend of its path lines and strike markers.

    Args:
        result: A :class:`~warp_percussion.pipeline.run.RunResult`.
        path: Output file; None opens an interactive window (needs a display).
        variants: Variant indices or a selection string (``"0,3,5-9"``, ``"all"``, ``"first:8"``);
            default the first; several are drawn side by side in a grid of views.
        time: Time [s] of a still (default: the first strike's onset, or 0 without strikes).
        fps: Frames per second of an animation (default 30; frames resampled as in
            :func:`warp_percussion.outputs.shapes.playback`).
        size: Image size (width, height) [px] of each view.

    Returns:
        The written file, or None for a window.

    Raises:
        UserError: Bad suffix, time, fps or selection; no display for a window; no way to render.
    """
    chosen = [0] if variants is None else select_variants(variants, result.variant_count)
    suffix = None if path is None else Path(path).suffix.lower()
    if path is not None:
        path = Path(path)
        if suffix not in STILL_SUFFIXES + ANIMATION_SUFFIXES:
            raise UserError(f"{str(path)!r}: expected a file ending in {', '.join(STILL_SUFFIXES)} (a frame) or "
                            f"{', '.join(ANIMATION_SUFFIXES)} (an animation)")
        if not path.parent.is_dir():
            raise UserError(f"{str(path)!r}: folder {str(path.parent)!r} does not exist")
    elif not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise UserError("no display for an interactive window; pass --out FILE.png|.mp4|.gif")
    time_axis = result.trajectories["time"]
    if time is not None and not (time_axis[0] <= time <= time_axis[-1]):
        raise UserError(f"--time {time!r}: expected a time within the run, {time_axis[0]:g} to {time_axis[-1]:g} s")
    if suffix in ANIMATION_SUFFIXES:
        frames = playback(time_axis, fps=fps or DEFAULT_ANIMATION_FPS)
    else:
        if time is None:
            onsets = result.strikes["time"][result.strikes["variant"].isin(chosen)]
            time = float(onsets.min()) if len(onsets) else float(time_axis[0])
        frames = playback_at(time_axis, [time])
    scene = _Scene(result, chosen, frames, size, offscreen=path is not None)
    if path is None:
        scene.pose(0)
        scene.plotter.show()
        return None
    try:
        if suffix in STILL_SUFFIXES:
            scene.pose(0)
            atomic_write_path(path, lambda tmp: _write_still(scene, tmp, suffix))
        else:
            atomic_write_path(path, lambda tmp: _write_animation(scene, tmp, suffix))
    finally:
        scene.plotter.close()
    return path


@dataclass(frozen=True)
class _TakeView:
    """A played take seen as a one-variant run: what :class:`_Scene` draws."""

    drums: list
    characters: list
    trajectories: dict
    strikes: object
    variant_count: int = 1


def render_take(result, kit, path, *, fps: float = DEFAULT_ANIMATION_FPS, size: tuple[int, int] = (960, 720),
                audio=None) -> Path:
    """Render a played take (:class:`~warp_percussion.pipeline.play.TakeResult` with its motion) as an
    ``.mp4`` of the kit (its plates swinging) and the drummer with the tips' paths and a marker per strike; ``audio`` (a WAV
    file, the take's sound) is muxed in by imageio's ffmpeg.

    Raises:
        UserError: Bad suffix, or a take played without its motion recorded.
    """
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise UserError(f"{str(path)!r}: a take's video is an .mp4")
    take_motion(result, "video")
    scene = _take_scene(result, kit, fps, size)
    try:
        atomic_write_path(path, lambda tmp: _write_animation(scene, tmp, ".mp4", audio=audio))
    finally:
        scene.plotter.close()
    return path


def _take_scene(result, kit, fps: float, size: tuple[int, int]) -> _Scene:
    """The off-screen scene of a played take with its motion: the kit, its plates swinging, the drummer."""
    m = result.motion
    time = m["time"] - m["time"][0]
    view = _TakeView(drums=[kit.drums()], characters=[kit.character], strikes=take_strike_table(result),
                     trajectories={"time": time, **{f: m[f][None] for f in ("body_pos", "body_rot", "tip", "tip_ref",
                                                                              "tilt")}})
    return _Scene(view, [0], playback(time, fps=fps), size, offscreen=True)


def _write_still(scene, tmp: str, suffix: str) -> None:
    from PIL import Image

    Image.fromarray(scene.plotter.screenshot(return_img=True)).save(tmp, format=STILL_FORMATS[suffix])


def _write_animation(scene, tmp: str, suffix: str, audio=None) -> None:
    """Every frame of ``scene`` into ``tmp``; an ``.mp4`` gets ``audio`` (a sound file) as its track."""
    import imageio.v2 as imageio

    frames = scene.frames
    if suffix == ".gif":
        from PIL import Image

        images = []
        for k in range(frames.frame_count):
            scene.pose(k, accumulate_markers=True)
            images.append(Image.fromarray(scene.plotter.screenshot(return_img=True)))
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], loop=0,
                       duration=int(round(1000 / frames.fps)), optimize=False, disposal=1)
        return
    with imageio.get_writer(tmp, format="FFMPEG", fps=frames.fps, codec="libx264", quality=7,
                            macro_block_size=16, ffmpeg_log_level="error",
                            **({} if audio is None else {"audio_path": str(audio), "audio_codec": "aac"})) as writer:
        for k in range(frames.frame_count):
            scene.pose(k, accumulate_markers=True)
            writer.append_data(scene.plotter.screenshot(return_img=True))


def _pyvista(offscreen: bool):
    """pyvista, set up to render without a display where there is none."""
    headless = not os.environ.get("DISPLAY")
    if headless:
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista

    pyvista.OFF_SCREEN = offscreen
    return pyvista


class _Scene:
    """A plotter with one view per variant; :meth:`pose` moves the bodies to a frame of the
    :class:`~warp_percussion.outputs.shapes.Playback` ``frames``."""

    def __init__(self, result, variants: list[int], frames, size, offscreen: bool):
        pv = _pyvista(offscreen)
        columns = max(1, math.ceil(math.sqrt(len(variants))))
        rows = math.ceil(len(variants) / columns)
        try:
            self.plotter = pv.Plotter(off_screen=offscreen, shape=(rows, columns),
                                      window_size=(size[0] * columns, size[1] * rows), border=False)
        except Exception as exc:  # VTK raises plain RuntimeErrors when no OpenGL context can be made
            raise UserError(f"cannot open an off-screen OpenGL context ({exc}); install Mesa's EGL "
                            "(apt-get install libegl1 libgl1-mesa-dri) or xvfb") from None
        self.plotter.set_background(BACKGROUND)
        self.result = result
        self.variants = variants
        self.frames = frames
        self.poses = []  # per view: body poses at every playback frame, (frame_count, n, 4, 4)
        self.plates = []  # per view: [(a swinging plate's piece, its actors, its motion at every playback frame)]
        self.bodies = []  # per view: [(actor, body index)]
        self.markers = []  # per view: [(actor, onset [s])]
        self.labels = []
        for view, v in enumerate(variants):
            self.plotter.subplot(view // columns, view % columns)
            self._build(pv, v, size[0] / size[1])

    def _build(self, pv, v: int, aspect: float):
        result, plotter = self.result, self.plotter
        style = {"smooth_shading": True, "ambient": 0.35, "diffuse": 0.65, "specular": 0.1}
        traj = result.trajectories
        plates = []  # (piece, its actors, their world motion at every playback frame (K, 4, 4))
        for p, drum in enumerate(_pieces(result.drums[v])):
            actors = [plotter.add_mesh(pv.Cylinder(center=drum.center - 0.5 * HEAD_THICKNESS * drum.normal,
                                                   direction=drum.normal, radius=drum.radius, height=HEAD_THICKNESS,
                                                   resolution=96), color=COLORS["head"], **style),
                      plotter.add_mesh(pv.Cylinder(center=drum.center - (HEAD_THICKNESS + 0.5 * drum.shell_depth)
                                                   * drum.normal, direction=drum.normal,
                                                   radius=SHELL_RADIUS_SCALE * drum.radius, height=drum.shell_depth,
                                                   resolution=96, capping=False), color=COLORS["shell"], **style)]
            points, quads = rim_mesh(drum)
            faces = np.hstack([np.full((len(quads), 1), 4), quads]).ravel()
            actors.append(plotter.add_mesh(pv.PolyData(points @ drum.frame() + drum.center, faces), color=COLORS["rim"],
                                           **style))
            if "tilt" in traj and drum.plate_inertia > 0.0:  # a plate swinging on its stand, about its centre
                tilt = self.frames.positions(traj["tilt"][v][:, p], axis=0)
                plates.append((p, actors, plate_poses(drum, tilt) @ np.linalg.inv(drum_pose(drum))))
        self.plates.append(plates)
        self.poses.append(body_matrices(self.frames.positions(traj["body_pos"][v], axis=0),
                                        self.frames.rotations(traj["body_rot"][v], axis=0)))
        bodies = []
        for shape in character_shapes(result.characters[v]):
            mesh = _shape_mesh(pv, shape)
            actor = plotter.add_mesh(mesh, color=COLORS[shape.role], **style)
            bodies.append((actor, shape.body))
        self.bodies.append(bodies)
        for h in range(result.characters[v].hand_count):
            for key, color in (("tip", "tip_path"), ("tip_ref", "reference_path")):
                plotter.add_mesh(pv.lines_from_points(traj[key][v, :, h]), color=COLORS[color], line_width=2)
        rows = result.strikes[result.strikes["variant"] == v]
        markers = []
        for row, r in zip(rows.to_dict("records"), marker_radius(rows["peak_force"].to_numpy())):
            sphere = pv.Sphere(radius=float(r), center=(row["world_x"], row["world_y"], row["world_z"]))
            markers.append((plotter.add_mesh(sphere, color=COLORS["marker"], **style), row["time"]))
        self.markers.append(markers)
        self.labels.append(plotter.add_text("", position="upper_left", font_size=10, color="white"))
        plotter.add_legend([[label, COLORS[role], face] for label, role, face in LEGEND], bcolor=BACKGROUND,
                           loc="lower left", size=(0.3, 0.12))
        camera = camera_for(result, v, aspect=aspect)
        plotter.camera.position = tuple(camera.position)
        plotter.camera.focal_point = tuple(camera.focal_point)
        plotter.camera.up = tuple(camera.view_up)
        plotter.camera.view_angle = camera.view_angle
        plotter.camera.clipping_range = (0.05, 20.0)

    def pose(self, k: int, *, accumulate_markers: bool = False) -> None:
        """Move every view to playback frame ``k``; with ``accumulate_markers`` only the strikes
        begun by then (within half a frame) are shown."""
        t = self.frames.time[k]
        for view, v in enumerate(self.variants):
            for actor, body in self.bodies[view]:
                actor.user_matrix = self.poses[view][k, body]
            for _, actors, motion in self.plates[view]:
                for actor in actors:
                    actor.user_matrix = motion[k]
            for actor, onset in self.markers[view]:
                actor.SetVisibility(bool(not accumulate_markers or onset <= t + 0.5 / self.frames.fps))
            take = isinstance(self.result, _TakeView)
            self.labels[view].SetText(2, f"t = {t:.3f} s" if take else f"variant {v}   t = {t:.3f} s")
        self.plotter.render()


def _shape_mesh(pv, shape):
    """A pyvista mesh of a :class:`~warp_percussion.outputs.shapes.Shape`, in its body frame."""
    if shape.kind == "sphere":
        return pv.Sphere(radius=shape.radius, center=tuple(shape.center), theta_resolution=24, phi_resolution=16)
    mesh = pv.Cylinder(center=tuple(shape.center), direction=tuple(shape.axis), radius=shape.radius,
                       height=shape.length, resolution=24)
    if shape.kind == "capsule":
        for end in (-0.5, 0.5):
            mesh = mesh.merge(pv.Sphere(radius=shape.radius, center=tuple(shape.center + end * shape.length * shape.axis),
                                        theta_resolution=24, phi_resolution=16))
    return mesh
