"""Files from other tools: C3D written by ezc3d and by the ``c3d`` package, our C3D read by both, BVH
exported and imported by Blender (bpy, in a child process), OptiTrack Motive and Vicon CSV exports.

Every expected value comes from the other tool or from the numbers given to it, never from our own
writer read back by our own reader.
"""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.blender import run_blender
from tests.mocap.test_formats import arm_skeleton
from warp_percussion.core.errors import UserError
from warp_percussion.mocap.bvh import read_bvh, write_bvh
from warp_percussion.mocap.c3d import read_c3d, write_c3d
from warp_percussion.mocap.captures import MarkerCapture, RigidBodyCapture
from warp_percussion.mocap.cleaning import MocapWarning
from warp_percussion.mocap.csv import read_motive_csv, read_vicon_csv
from warp_percussion.mocap.importer import MAX_CUTOFF_RATIO, import_mocap_report, read_capture, stick_tracks


@pytest.fixture
def ezc3d():
    """The ezc3d package (only the C3D tests skip without it)."""
    return pytest.importorskip("ezc3d")


@pytest.fixture
def c3d():
    """The ``c3d`` package (only the C3D tests skip without it)."""
    return pytest.importorskip("c3d")


BLENDER_SCRIPT = Path(__file__).with_name("blender_bvh.py")
#: Blender writes BVH numbers with 6 decimals and computes in float32.
BLENDER_TOLERANCE = 3e-5


def marker_tracks(frames: int, count: int, rate: float, seed: int) -> np.ndarray:
    """Smooth marker paths [mm], shape (frames, count, 3), around a point 1 m up."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / rate
    phase = rng.uniform(0.0, 2.0 * np.pi, (1, count, 3))
    return np.array([0.0, 0.0, 1000.0]) + rng.uniform(50.0, 400.0, (1, count, 3)) * np.sin(3.0 * t + phase)


# --------------------------------------------------------------------------------------------
# C3D


@pytest.mark.parametrize("rate, analog_per_frame", [(100.0, 10), (250.0, 4)])
def test_ezc3d_file_with_analogs_and_empty_text_parameters(tmp_path, rate, analog_per_frame, ezc3d):
    """An ezc3d file (float data, 3 analog channels, empty text parameters, a missing marker) reads to the
    points given to ezc3d, in metres, at its rate, with its labels; the missing samples are gaps."""
    frames, labels = 60, ("tip", "butt", "shoulder")
    mm = marker_tracks(frames, 3, rate, seed=1)
    points = np.ones((4, 3, frames))
    points[:3] = np.moveaxis(mm, 0, -1).transpose(1, 0, 2)
    points[:3, 1, 20:23] = np.nan  # ezc3d writes NaN points as residual -1
    capture = ezc3d.c3d()
    capture["parameters"]["POINT"]["RATE"]["value"] = [rate]
    capture["parameters"]["POINT"]["LABELS"]["value"] = labels
    capture["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    capture["parameters"]["ANALOG"]["RATE"]["value"] = [rate * analog_per_frame]
    capture["parameters"]["ANALOG"]["LABELS"]["value"] = ("fx", "fy", "fz")
    capture["data"]["points"] = points
    capture["data"]["analogs"] = np.random.default_rng(2).normal(size=(1, 3, frames * analog_per_frame))
    capture.add_parameter("SUBJECTS", "NAMES", "")  # an empty text parameter
    path = str(tmp_path / "ezc3d.c3d")
    capture.write(path)

    read = read_c3d(path, max_gap=None)
    assert read.labels == labels and read.rate == rate and read.frame_count == frames
    expected = mm / 1000.0
    expected[20:23, 1] = np.nan
    np.testing.assert_allclose(read.positions, expected, atol=1e-7)  # float32 data
    with pytest.warns(MocapWarning, match="marker 'butt': 3 frame"):
        filled = read_c3d(path)
    assert np.isfinite(filled.positions).all()


@pytest.mark.parametrize("point_scale, rate", [(-1.0, 120.0), (0.1, 480.0)])
def test_c3d_package_float_and_integer_files(tmp_path, point_scale, rate, c3d):
    """The ``c3d`` package's files (float, and 16-bit integers of 0.1 mm) with 2 analog channels at 4 samples
    per frame read to the points given to it (integers within one 0.1 mm step), a masked point as a gap."""
    frames, count = 40, 2
    mm = marker_tracks(frames, count, rate, seed=3)
    writer = c3d.Writer(point_rate=rate, analog_rate=4 * rate, point_scale=point_scale)
    writer.set_point_labels(["TIP", "BUTT"])
    writer.set_analog_labels(["A1", "A2"])
    analog = np.random.default_rng(4).normal(size=(2, 4)).astype(np.float32)
    pairs = np.empty((frames, 2), dtype=object)  # (points, analog) per frame, as add_frames takes them
    for f in range(frames):
        points = np.zeros((count, 5), np.float32)
        points[:, :3] = mm[f]
        points[:, 3] = -1.0 if f == 10 else 0.0  # frame 10: the points are invalid
        pairs[f] = points, analog
    writer.add_frames(pairs)
    path = tmp_path / "c3dpkg.c3d"
    with open(path, "wb") as handle:
        writer.write(handle)

    read = read_c3d(path, max_gap=None)
    assert read.labels == ("TIP", "BUTT") and read.rate == rate and read.frame_count == frames
    expected = mm / 1000.0
    expected[10] = np.nan
    step = 1e-4 if point_scale > 0 else 1e-7
    np.testing.assert_allclose(read.positions, expected, atol=step * 1.01)


@pytest.mark.parametrize("integer_scale", [None, 0.1])
def test_our_c3d_files_read_by_ezc3d_and_the_c3d_package(tmp_path, integer_scale, ezc3d, c3d):
    """Our float and 16-bit files: ezc3d and the c3d package read the same labels, rate and points (mm) as
    were written, and both see the missing samples as invalid."""
    rate, frames = 200.0, 30
    mm = marker_tracks(frames, 2, rate, seed=5)
    metres = mm / 1000.0
    metres[5:7, 0] = np.nan
    path = tmp_path / "ours.c3d"
    write_c3d(path, MarkerCapture(rate, ("TIP", "BUTT"), metres), units="mm", integer_scale=integer_scale)
    step = 0.1 if integer_scale else 1e-4

    other = ezc3d.c3d(str(path))
    assert tuple(other["parameters"]["POINT"]["LABELS"]["value"]) == ("TIP", "BUTT")
    assert other["parameters"]["POINT"]["RATE"]["value"][0] == rate
    ez_points = np.moveaxis(other["data"]["points"][:3], -1, 0).transpose(0, 2, 1)  # (frames, markers, 3)
    assert np.isnan(ez_points[5:7, 0]).all()
    np.testing.assert_allclose(np.nan_to_num(ez_points), np.nan_to_num(mm * np.isfinite(metres)), atol=step)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # no analog data, no POINT:DESCRIPTIONS
        with open(path, "rb") as handle:
            reader = c3d.Reader(handle)
            assert [label.strip() for label in reader.point_labels] == ["TIP", "BUTT"]
            assert reader.point_rate == rate
            rows = [points for _, points, _ in reader.read_frames()]
    pkg = np.stack(rows)
    assert (pkg[5:7, 0, 3] < 0).all() and (pkg[np.r_[0:5, 7:frames], :, 3] >= 0).all()
    valid = np.isfinite(metres).all(axis=2)
    np.testing.assert_allclose(pkg[..., :3][valid], mm[valid], atol=step)


# --------------------------------------------------------------------------------------------
# BVH from and into Blender


def blender(action: str, bvh: Path, out: Path) -> dict:
    """Run Blender's exporter or importer (tests/mocap/blender_bvh.py) in a child process; its bone heads [m]."""
    run_blender(BLENDER_SCRIPT, action, bvh, out)
    data = np.load(out)
    return {"names": [str(n) for n in data["names"]], "heads": data["heads"]}


def joint_positions(path: Path, names, **options) -> np.ndarray:
    """Our world positions of the named BVH joints, shape (frames, joints, 3) [m]."""
    markers = read_bvh(path, **options).positions()
    return np.stack([markers.marker(name) for name in names], axis=1)


def test_blender_default_bvh_export_reads_to_blenders_positions(tmp_path):
    """Blender's default export (position channels on every unconnected bone, a root offset of 1 m, rotation
    orders XYZ, ZXY, quaternion-as-XYZ, YZX, z up as Blender is) reads to the bone heads Blender computes."""
    expected = blender("export", tmp_path / "blender.bvh", tmp_path / "blender.npz")
    ours = joint_positions(tmp_path / "blender.bvh", expected["names"], units="m", up_axis="z")
    assert ours.shape == expected["heads"].shape
    np.testing.assert_allclose(ours, expected["heads"], atol=BLENDER_TOLERANCE)


YUP_BVH = """HIERARCHY
ROOT Hips
{
\tOFFSET 0.0 142.33 0.0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Arm
\t{
\t\tOFFSET 15.0 20.0 -3.0
\t\tCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
\t\tJOINT Stick
\t\t{
\t\t\tOFFSET 30.0 0.0 0.0
\t\t\tCHANNELS 3 Xrotation Zrotation Yrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 40.0 0.0 5.0
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.041667
1 140 3 10 20 30 12 22 -1 5 10 15 30 -20 10
2 145 -3 -40 25 60 14 21 1 50 -30 0 -5 10 70
-3 139 8 10 -70 30 10 18 0 5 0 60 25 25 -25
"""


def test_y_up_bvh_with_positions_on_every_joint_reads_as_blender_imports_it(tmp_path):
    """A y-up BVH in cm with a root OFFSET of 142.33 cm and position channels on two joints: Blender's
    default import (y up, -z forward) and ours (up_axis y) place every joint at the same world point; the
    root is not raised by its OFFSET (the position channels replace it)."""
    path = tmp_path / "yup.bvh"
    path.write_text(YUP_BVH)
    expected = blender("import", path, tmp_path / "yup.npz")
    ours = joint_positions(path, expected["names"], units="cm", up_axis="y")
    np.testing.assert_allclose(100.0 * ours, expected["heads"], atol=100.0 * BLENDER_TOLERANCE)
    np.testing.assert_allclose(ours[0, 0], [0.01, -0.03, 1.40], atol=1e-12)


def test_our_bvh_files_import_into_blender_at_the_skeletons_joint_positions(tmp_path):
    """A skeleton that write_bvh writes (y up, cm, the root's position channels and an OFFSET, Euler orders ZXY,
    Y and XY on the joints below): Blender's default import puts every joint where the skeleton's own angles
    and offsets do, on every frame."""
    capture = arm_skeleton(frames=30)
    path = tmp_path / "ours.bvh"
    write_bvh(path, capture, units="cm", up_axis="y")
    expected = blender("import", path, tmp_path / "ours.npz")
    positions = capture.positions()
    joints = np.stack([positions.marker(name) for name in expected["names"]], axis=1)
    assert expected["heads"].shape == joints.shape and sorted(expected["names"]) == sorted(capture.joints)
    np.testing.assert_allclose(100.0 * joints, expected["heads"], atol=100.0 * BLENDER_TOLERANCE)


def test_low_rate_bvh_imports_with_the_cutoff_lowered_and_named(tmp_path):
    """A 24 Hz BVH (Blender's default rate) imports with the default 12 Hz cutoff lowered to 9.6 Hz, with a
    warning that names the file and --cutoff."""
    rate, frames = 24.0, 72
    t = np.arange(frames) / rate
    lines = ["HIERARCHY", "ROOT stick", "{", " OFFSET 0 0 0", " CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation",
             " End Site", " {", "  OFFSET 0 0 -40", " }", "}", "MOTION", f"Frames: {frames}", f"Frame Time: {1 / rate:.6f}"]
    height = 120.0 + 30.0 * np.abs(np.sin(2.0 * np.pi * (t + 0.1)))  # the stick falls and rebounds twice a second
    lines += [f"20 -10 {z:.4f} 10 0 0" for z in height]
    path = tmp_path / "low.bvh"
    path.write_text("\n".join(lines) + "\n")
    with pytest.warns(MocapWarning, match=r"low\.bvh: a 24 Hz capture cannot be filtered at cutoff 12 Hz.*9\.6 Hz.*--cutoff"):
        reference, _ = import_mocap_report(path, tip="stick:end", butt="stick", units="cm", up_axis="z",
                                           shoulder=[0.2, -0.1, 1.4], head_normal=[0, 0, 1], ik_iterations=5)
    assert reference.rate == rate  # Blender's 0.041667 s frame time is 24 Hz
    assert MAX_CUTOFF_RATIO * rate == pytest.approx(9.6)


# --------------------------------------------------------------------------------------------
# CSV exports of capture systems


def motive_export(path: Path, rotation_type: str, units: str, rate: float, frames: int, seed: int):
    """Write a Motive-style export (y up) of rigid body 'Stick' and marker 'Shoulder', with trailing commas
    and a gap; returns the body's y-up poses (positions in ``units``, scipy rotations) and the marker."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / rate
    scale = {"Meters": 1.0, "Millimeters": 1000.0}[units]
    position = scale * np.stack((0.3 + 0.1 * np.sin(4 * t), 0.8 + 0.2 * np.abs(np.sin(6 * t)), -0.2 + 0.05 * t), axis=1)
    rotvec = 0.6 * np.sin(np.outer(t, rng.uniform(1, 5, 3)) + rng.uniform(0, 3, 3))
    rotation = Rotation.from_rotvec(rotvec)
    shoulder = scale * np.array([0.1, 1.4, 0.05]) + 0.0 * position
    if rotation_type == "Quaternion":
        angles, axes = rotation.as_quat(), "XYZW"
    else:
        angles, axes = rotation.as_euler(rotation_type, degrees=True), rotation_type
        order = {a: k for k, a in enumerate(axes)}
        angles, axes = angles[:, [order[a] for a in "XYZ"]], "XYZ"  # Motive writes X, Y, Z columns
    width = len(axes)
    header = [
        (f"Format Version,1.23,Take Name,take,Capture Frame Rate,{rate:.6f},Export Frame Rate,{rate:.6f},"
         f"Total Frames in Take,{frames},Rotation Type,{rotation_type},Length Units,{units},Coordinate Space,Global,"),
        "",
        ",," + ",".join(["Rigid Body"] * (width + 4) + ["Marker"] * 3) + ",",
        ",," + ",".join(["Stick"] * (width + 4) + ["Shoulder"] * 3) + ",",
        ",," + ",".join(["1"] * (width + 4) + ["2"] * 3) + ",",
        ",," + ",".join(["Rotation"] * width + ["Position"] * 3 + ["Mean Marker Error"] + ["Position"] * 3) + ",",
        "Frame,Time (Seconds)," + ",".join(list(axes) + ["X", "Y", "Z", ""] + ["X", "Y", "Z"]) + ",",
    ]
    rows = []
    for f in range(frames):
        cells = [str(f), f"{t[f]:.6f}"]
        if 30 <= f < 33:
            cells += [""] * (width + 4)  # the body is lost for 3 frames
        else:
            cells += [f"{v:.8f}" for v in angles[f]] + [f"{v:.8f}" for v in position[f]] + ["0.0002"]
        cells += [f"{v:.6f}" for v in shoulder[f]]
        rows.append(",".join(cells) + ",")
    path.write_text("\n".join(header + rows) + "\n")
    return position / scale, rotation, shoulder / scale


Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # y-up file axes -> world (x, -z, y)


@pytest.mark.parametrize("rotation_type, units", [("Quaternion", "Meters"), ("XYZ", "Millimeters"), ("ZXY", "Meters")])
def test_motive_export_reads_rigid_bodies_and_markers(tmp_path, rotation_type, units):
    """A Motive export (quaternions or Euler angles by axis column, m or mm, y up, trailing commas, a 3-frame
    gap) reads to the poses given, in world axes: positions within 1 µm, rotations within 1e-6 rad off the
    gap; the marker is a body without rotation."""
    rate, frames = 240.0, 90
    path = tmp_path / "motive.csv"
    position, rotation, shoulder = motive_export(path, rotation_type, units, rate, frames, seed=6)
    with pytest.warns(MocapWarning, match="'Stick': 3 frame"):
        capture = read_capture(path)
    assert isinstance(capture, RigidBodyCapture) and capture.rate == rate and capture.names == ("Stick", "Shoulder")
    keep = np.r_[0:30, 33:frames]
    np.testing.assert_allclose(capture.marker("Stick")[keep], position[keep] @ Y_UP.T, atol=1e-6)
    np.testing.assert_allclose(capture.marker("Shoulder"), shoulder @ Y_UP.T, atol=1e-6)
    world = Y_UP @ rotation.as_matrix() @ Y_UP.T
    np.testing.assert_allclose(capture.rotation[keep, 0], world[keep], atol=1e-6)
    assert np.isfinite(capture.rotation).all()  # the gap is filled


def test_rigid_body_orientation_gives_the_stick_axis_without_a_butt(tmp_path):
    """With a stick body and no butt marker, the tip is the body point tip_offset, in the body frame as
    Motive defines it (y up, like its world: the file's point is position + R·offset, then turned to
    world axes), and the butt lies on the body's axis through it, as far behind the origin."""
    path = tmp_path / "motive.csv"
    position, rotation, _ = motive_export(path, "Quaternion", "Meters", 240.0, 60, seed=7)
    with pytest.warns(MocapWarning, match="'Stick': 3 frame"):
        capture = read_capture(path)
    offset = np.array([0.05, 0.2, -0.03])  # the tip mostly along the body's y, Motive's up
    tips, butts, shoulders = stick_tracks(capture, tip="Stick", shoulder="Shoulder", tip_offset=list(offset))
    keep = np.r_[0:30, 33:60]
    axis = (Y_UP @ rotation.as_matrix() @ offset)[keep]  # the file's body offset R·offset, in world axes
    np.testing.assert_allclose(tips[keep, 0] - butts[keep, 0], 2.0 * axis, atol=1e-6)
    np.testing.assert_allclose(tips[keep, 0], position[keep] @ Y_UP.T + axis, atol=1e-6)
    assert shoulders.shape == (60, 1, 3)


def test_vicon_export_reads_trajectories_after_a_devices_section(tmp_path):
    """A Vicon Nexus export (Devices section at 1000 Hz, then Trajectories at 100 Hz in mm, trailing commas,
    an empty cell run) reads the trajectories to the values written, in metres, z up, gaps filled."""
    rate, frames = 100.0, 50
    mm = marker_tracks(frames, 2, rate, seed=8)
    lines = ["Devices", "1000", ",,Force Plate,,", "Frame,Sub Frame,Fx,Fy,", ",,N,N,"]
    lines += [f"{f // 10 + 1},{f % 10},0.1,0.2," for f in range(30)] + [""]
    lines += ["Trajectories", f"{rate:g}", ",,Player:TIP,,,Player:BUTT,,,", "Frame,Sub Frame,X,Y,Z,X,Y,Z,", ",,mm,mm,mm,mm,mm,mm,"]
    for f in range(frames):
        tip = ",,," if 20 <= f < 22 else ",".join(f"{v:.5f}" for v in mm[f, 0]) + ","
        lines.append(f"{f + 1},0," + tip + ",".join(f"{v:.5f}" for v in mm[f, 1]) + ",")
    path = tmp_path / "vicon.csv"
    path.write_text("\n".join(lines) + "\n")
    read = read_vicon_csv(path, max_gap=None)
    assert read.labels == ("Player:TIP", "Player:BUTT") and read.rate == rate
    expected = mm / 1000.0
    expected[20:22, 0] = np.nan
    np.testing.assert_allclose(read.positions, expected, atol=1e-8)
    with pytest.warns(MocapWarning):
        assert np.isfinite(read_capture(path).positions).all()


def test_motive_file_without_units_is_refused_naming_the_key(tmp_path):
    """A Motive export in length units the reader does not know is refused, naming the header key."""
    path = tmp_path / "bad.csv"
    motive_export(path, "Quaternion", "Meters", 120.0, 10, seed=9)
    path.write_text(path.read_text().replace("Length Units,Meters", "Length Units,Furlongs"))
    with pytest.raises(UserError, match=r"bad\.csv: 'Length Units'.*'Furlongs'.*Meters"):
        read_motive_csv(path)


# --------------------------------------------------------------------------------------------
# Damaged files: every reader names the file, the place and what it expected


def _c3d_positions() -> np.ndarray:
    """The markers TIP and BUTT of the small C3D [m], shape (50, 2, 3): 50 frames at 100 Hz."""
    t = np.arange(50)[:, None] / 100.0
    return np.stack([np.hstack([0.1 * np.sin(t), 0 * t, 1 + 0.1 * t]), np.hstack([0 * t, 0.1 * np.cos(t), 1.2 + 0 * t])], 1)


def _c3d_bytes(tmp_path: Path, writer: str) -> bytes:
    """A small valid float C3D (markers TIP and BUTT in mm, 50 frames at 100 Hz) as bytes, written by our writer
    or by ezc3d."""
    positions = _c3d_positions()
    path = tmp_path / f"good-{writer}.c3d"
    if writer == "ours":
        write_c3d(path, MarkerCapture(100.0, ("TIP", "BUTT"), positions))
    else:
        capture = pytest.importorskip("ezc3d").c3d()
        capture["parameters"]["POINT"]["RATE"]["value"] = [100.0]
        capture["parameters"]["POINT"]["LABELS"]["value"] = ("TIP", "BUTT")
        capture["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
        capture["data"]["points"] = np.concatenate((1e3 * positions.transpose(2, 1, 0), np.ones((1, 2, 50))))
        capture.write(str(path))
    return path.read_bytes()


def _edit(data: bytes, at: int, new: bytes) -> bytes:
    return data[:at] + new + data[at + len(new):]


def _record(data: bytes, name: bytes) -> int:
    """Byte of the first parameter record called ``name`` (the POINT group's, which both writers put first)."""
    return data.index(name) - 2


def _value(data: bytes, name: bytes) -> int:
    """Byte of that record's data: past its name, next-record offset, type and dimensions (C3D parameter records)."""
    here = _record(data, name) + 2 + len(name)
    return here + 4 + data[here + 3]


def _point_data(data: bytes) -> int:
    """Byte where the 3D points start: header word 9's block."""
    return (struct.unpack_from("<H", data, 16)[0] - 1) * 512


BVH_TEXT = YUP_BVH
C3D_DAMAGE = [  # name, damage, message (of the damaged bytes)
    ("parameters-past-end", lambda d: _edit(d, 0, b"\xc8"),
     lambda d: f"header byte 1 puts the parameter section at block 200; expected a block from 2 to {len(d) // 512}"),
    ("frames-backwards", lambda d: _edit(d, 6, struct.pack("<HH", 5, 0)), lambda d: "first frame 5, last frame 0"),
    ("data-past-end", lambda d: _edit(d, _value(d, b"DATA_START"), struct.pack("<h", 300)),
     lambda d: "POINT:DATA_START (or header word 9) puts the 3D data at block 300"),
    ("record-points-back", lambda d: _edit(d, _record(d, b"USED") + 6, struct.pack("<h", -20)),
     lambda d: f"parameter 'USED' at byte {_record(d, b'USED')} points back to byte {_record(d, b'USED') + 6 - 20}"),
    ("same-label", lambda d: d.replace(b"BUTT", b"TIP "), lambda d: "POINT:LABELS names 'TIP' more than once"),
    ("truncated-data", lambda d: d[: _point_data(d) + 43 * 2 * 16],  # 43 frames of 2 float points
     lambda d: "the file declares 50 frames but holds only 43"),
]
TEXT_DAMAGE = [
    ("short-line.bvh", BVH_TEXT.replace("2 145 -3 -40 25 60 14 21 1 50 -30 0 -5 10 70", "2 145 -3 -40 25 60 14 21 1 50 -30 0 -5"),
     "line 25: expected 15 numbers (one per channel of the hierarchy), found 13"),
    ("nan-row.bvh", BVH_TEXT.replace("2 145 -3", "2 nan -3"), "line 25, number 2: expected a finite number, found 'nan'"),
    ("few-frames.bvh", BVH_TEXT.replace("Frames: 3", "Frames: 4"), "'Frames:' at line 22 gives 4 frame(s); the motion "
     "has 3 line(s); the file ends early"),
    ("no-rows.csv", "T_x,T_y,T_z\n", "line 1 (the header) is followed by no data rows"),
    ("inf-cell.csv", "T_x,T_y,T_z\n1,2,3\n1,inf,3\n", "column 'T_y' has non-numeric or infinite values at line(s) 3"),
    ("huge-cell.csv", "T_x,T_y,T_z\n" + "".join(f"{k},200,1000\n" for k in range(6)) + "1e30,200,1000\n"
     + "".join(f"{k},200,1000\n" for k in range(6)), "no length unit mends: the farthest point is at frame 6 (line 8)"),
    ("motive-rate.csv", None, "line 1: 'Export Frame Rate' is '0.000000'; expected a rate > 0 Hz"),
]


@pytest.mark.parametrize("writer", ["ours", "ezc3d"])
@pytest.mark.parametrize("name, damage, message", C3D_DAMAGE, ids=[c[0] for c in C3D_DAMAGE])
def test_damaged_c3d_is_refused_naming_the_place(tmp_path, name, damage, message, writer):
    """A file from our writer or from ezc3d (its own layout: other parameters, groups and padding), damaged:
    header pointers past the end, a frame range that runs backwards, a parameter record pointing back, a label
    used twice, point data cut short: one UserError naming the file and the field. The undamaged file reads."""
    good = _c3d_bytes(tmp_path, writer)
    capture = read_c3d(tmp_path / f"good-{writer}.c3d")
    assert capture.labels == ("TIP", "BUTT") and capture.rate == 100.0
    np.testing.assert_allclose(capture.positions, _c3d_positions(), atol=1e-6)  # float32 mm, read back in m
    path = tmp_path / f"{name}.c3d"
    path.write_bytes(damage(good))
    with pytest.raises(UserError) as error:
        read_c3d(path)
    expected = message(path.read_bytes())
    assert str(error.value).startswith(f"{path}: ") and expected in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("name, text, message", TEXT_DAMAGE, ids=[c[0] for c in TEXT_DAMAGE])
def test_damaged_bvh_and_csv_are_refused_naming_the_line(tmp_path, name, text, message):
    """BVH motion lines short of the channels, a NaN, fewer lines than 'Frames:'; CSV with a header and no
    rows, an infinite cell, one absurd value in mm (no unit mends it: its line is named), a Motive export
    at 0 Hz: one UserError naming the file and the line or header field."""
    path = tmp_path / name
    if text is None:
        motive_export(path, "Quaternion", "Meters", 120.0, 10, seed=9)
        text = path.read_text().replace("Export Frame Rate,120.000000", "Export Frame Rate,0.000000")
    path.write_text(text)
    with pytest.raises(UserError) as error:
        if name.endswith(".bvh"):
            read_bvh(path, units="cm")
        else:
            read_capture(path, units="mm", rate=100.0, names=["T"])
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value) and "\n" not in str(error.value)
