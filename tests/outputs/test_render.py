"""Off-screen pyvista renders and matplotlib plots of a real run: checked by their pixels."""

import math

import numpy as np
import pytest

from warp_percussion.cli.main import main
from warp_percussion.core.rotations import quat_to_matrix
from warp_percussion.outputs import plots
from warp_percussion.outputs.render import BACKGROUND, camera_for, render

pytest.importorskip("pyvista")
Image = pytest.importorskip("PIL.Image")

WIDTH, HEIGHT = 640, 480


def project(camera, points, width=WIDTH, height=HEIGHT) -> np.ndarray:
    """Pixel (column, row) of world points [m] through a pinhole ``camera`` (vertical view angle),
    computed here independently of VTK, shape (..., 2)."""
    forward = camera.focal_point - camera.position
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, camera.view_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = np.asarray(points, float) - camera.position
    depth = d @ forward
    scale = math.tan(math.radians(camera.view_angle) / 2) * depth
    x, y = (d @ right) / (scale * width / height), (d @ up) / scale
    return np.stack([(x + 1) / 2 * width, (1 - y) / 2 * height], -1)


def pixel(image, point_px) -> np.ndarray:
    """Mean RGB [0, 255] of the 3×3 pixels around ``point_px``."""
    c, r = int(round(point_px[0])), int(round(point_px[1]))
    assert 1 <= c < image.shape[1] - 1 and 1 <= r < image.shape[0] - 1, f"{point_px} is off the image"
    return image[r - 1:r + 2, c - 1:c + 2, :3].reshape(-1, 3).mean(0)


def forearm_middle(result, v: int, k: int) -> np.ndarray:
    """World point [m] halfway down the forearm at recorded frame ``k``."""
    character = result.characters[v]
    j = character.joint_names.index("forearm_rotation")
    rotation = quat_to_matrix(result.trajectories["body_rot"][v, k, j])
    return result.trajectories["body_pos"][v, k, j] + rotation @ [0.0, 0.0, -0.5 * character.joints[j].length]


def test_still_shows_the_drum_and_the_arm_where_they_are(struck_run, tmp_path):
    """A PNG at t = 0: the head's centre is light (the head), the shell's front is red, the middle
    of the forearm is blue, the first strike's marker is yellow, a corner is the background, and
    the image has many colours."""
    path = render(struck_run, tmp_path / "frame.png", time=0.0, size=(WIDTH, HEIGHT))
    image = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert image.shape == (HEIGHT, WIDTH, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 100
    camera = camera_for(struck_run, 0, aspect=WIDTH / HEIGHT)
    drum = struck_run.drums[0]
    head = pixel(image, project(camera, drum.center))
    assert head.min() > 140 and head.max() - head.min() < 60, head  # light, nearly grey-beige
    toward_camera = camera.position - drum.center
    toward_camera -= (toward_camera @ drum.normal) * drum.normal
    shell_front = drum.center - 0.5 * drum.shell_depth * drum.normal + drum.radius * toward_camera / np.linalg.norm(
        toward_camera)
    shell = pixel(image, project(camera, shell_front))
    assert shell[0] > 1.8 * shell[1] and shell[0] > 1.8 * shell[2], shell
    arm = pixel(image, project(camera, forearm_middle(struck_run, 0, 0)))
    assert arm[2] > 1.4 * arm[0] and arm[2] > 60, arm
    strike = struck_run.strikes[struck_run.strikes["variant"] == 0].iloc[0]
    marker = pixel(image, project(camera, strike[["world_x", "world_y", "world_z"]].to_numpy(float)))
    assert marker[0] > 150 and marker[1] > 0.6 * marker[0] and marker[2] < 0.4 * marker[0], marker
    assert np.allclose(image[2, WIDTH - 3], 255 * np.array(BACKGROUND), atol=3)


def test_grid_view_shows_each_variant(struck_run, tmp_path):
    """Two variants side by side: the image is two views wide and each view has its drum head at
    the projected head centre."""
    path = render(struck_run, tmp_path / "grid.png", variants="all", time=0.1, size=(WIDTH, HEIGHT))
    image = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert image.shape == (HEIGHT, 2 * WIDTH, 3)
    for view in range(2):
        camera = camera_for(struck_run, view, aspect=WIDTH / HEIGHT)
        head = pixel(image, project(camera, struck_run.drums[view].center) + [view * WIDTH, 0])
        assert head.min() > 140, head


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_animation_has_the_expected_frames(struck_run, tmp_path, suffix):
    """At 10 fps a 1 s run gives 11 frames; the picture changes between the first frame (stick
    raised) and the frame where the recorded tip is lowest (at a strike)."""
    import imageio.v3 as iio

    path = render(struck_run, tmp_path / f"stroke{suffix}", fps=10.0, size=(320, 240))
    frames = [np.asarray(f)[..., :3].astype(float) for f in iio.imiter(path)]
    duration = struck_run.trajectories["time"][-1]
    assert len(frames) == int(np.floor(duration * 10.0 + 1e-6)) + 1 == 11
    assert frames[0].shape[:2] == (240, 320)
    step = int(round(struck_run.info["record_rate"] / 10.0))
    tip_height = struck_run.trajectories["tip"][0, ::step, 0, 2]  # at the 10 fps frames
    low = int(np.argmin(tip_height))
    assert tip_height[0] - tip_height[low] > 0.1
    assert np.abs(frames[low] - frames[0]).mean() > 0.5


def test_cli_render_errors_exit_2(struck_run, tmp_path, capsys):
    """`render` with a bad suffix or a time outside the run exits 2 and writes nothing."""
    folder = struck_run.save(tmp_path / "run")
    assert main(["--quiet", "render", str(folder), "--out", str(tmp_path / "a.svg")]) == 2
    assert main(["--quiet", "render", str(folder), "--out", str(tmp_path / "a.png"), "--time", "9"]) == 2
    assert "--time" in capsys.readouterr().err
    assert not list(tmp_path.glob("a*"))


def test_plots_draw_the_run(struck_run, tmp_path):
    """Each plot writes a PNG that is not blank; comparing two labelled runs works."""
    runs = {"hybrid": struck_run, "again": struck_run}
    for name, call in (("error", lambda p: plots.tip_error_over_time(runs, p)),
                       ("paths", lambda p: plots.tip_trajectories(struck_run, p, variants=(0, 1))),
                       ("elbow", lambda p: plots.joint_angle(runs, p)),
                       ("strikes", lambda p: plots.strike_distributions(struck_run, p))):
        image = np.asarray(Image.open(call(tmp_path / f"{name}.png")).convert("RGB"))
        assert image.std() > 10, name
