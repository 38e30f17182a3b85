"""Mocap import end to end: C3D / CSV / BVH to the same reference, errors through import_mocap, and a
foreign capture (other studio, other performer size, noise) aligned so the simulated arm strikes at
every captured stroke."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import warp_percussion as wpc
from warp_percussion.bodies.drum import load_drum
from warp_percussion.cli import main
from warp_percussion.core.errors import UserError
from warp_percussion.gestures.ik import solve_ik
from warp_percussion.mocap.alignment import fit_sphere
from warp_percussion.mocap.bvh import write_bvh
from warp_percussion.mocap.c3d import write_c3d
from warp_percussion.mocap.captures import JointAngleCapture, MarkerCapture, matrix_to_euler
from warp_percussion.mocap.cleaning import MocapWarning
from warp_percussion.mocap.csv import write_csv
from warp_percussion.mocap.importer import import_mocap_report
from warp_percussion.mocap.intent import line_weight

RATE = 250.0
POSITION_TOLERANCE = 1e-4  # [m] round trips through files
ANGLE_TOLERANCE = 0.01  # [rad]
HIT_TOLERANCE = 1e-3  # [m] retargeted tip at a strike vs the intended head point
STRIKE_TIME_TOLERANCE = 0.020  # [s] simulated strike onset vs the captured strike
STRIKE_POSITION_TOLERANCE = 0.01  # [m]
NOISE = 3e-4  # [m] marker noise of the foreign capture


def stroke_path(head_point, *, period=0.4, count=6, height=0.15, spread=0.03, seed=0):
    """Tip-centre path [m] (frames, 3): strokes with sharp rebounds onto ``head_point`` ± ``spread``, and the impact times."""
    rng = np.random.default_rng(seed)
    impacts = 0.3 + period * np.arange(count) + rng.uniform(-0.02, 0.02, count)
    t = np.arange(int((impacts[-1] + 0.3) * RATE)) / RATE
    knots = np.concatenate(([0.0], impacts, [t[-1] + 1.0 / RATE]))
    seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    s = (t - knots[seg]) / (knots[seg + 1] - knots[seg])
    lobe = np.where(seg == 0, np.cos(0.5 * np.pi * s), np.where(seg == len(knots) - 2, np.sin(0.5 * np.pi * s),
                                                                   np.sin(np.pi * s)))
    spots = rng.uniform(-spread, spread, (count + 1, 2))
    xy = spots[np.clip(seg - 1, 0, count)] * (1 - s[:, None]) + spots[np.clip(seg, 0, count)] * s[:, None]
    return np.column_stack((head_point[:2] + xy, head_point[2] + height * lobe)), impacts


def played(character, drum, **kw):
    """FK tip and butt [m] of ``character`` playing strokes on ``drum`` (its tip centre touching the head)."""
    tip, impacts = stroke_path(drum.center + character.sticks[0].tip_radius * drum.normal, **kw)
    ik = solve_ik(character, tip[:, None])
    return ik.tip[:, 0], ik.butt[:, 0], impacts


def stick_bvh(tip, butt) -> JointAngleCapture:
    """A one-joint BVH skeleton: the joint at the butt, its end site at the tip."""
    axis = tip - butt
    length = float(np.linalg.norm(axis, axis=1).mean())
    z = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    rotation = np.stack((x, np.cross(z, x), z), axis=-1)
    return JointAngleCapture(
        rate=RATE, joints=("stick",), parents=(-1,), offsets=np.zeros((1, 3)),
        channels=(("stick", "X"), ("stick", "Y"), ("stick", "Z")), angles=matrix_to_euler(rotation, order="XYZ"),
        translations={"stick": butt}, end_sites={"stick": np.array([0.0, 0.0, length])},
    )


def test_c3d_csv_and_bvh_import_to_the_same_reference(tmp_path):
    """One capture written as C3D (mm), CSV (mm) and BVH (cm, y up) imports, with the alignment given as
    the identity, to the same reference: tips equal the captured ones within 0.1 mm (away from the strikes), joint angles
    agree within 0.01 rad, and the same strikes are found."""
    character, drum = wpc.load_character(), load_drum("snare")
    tip, butt, impacts = played(character, drum)
    capture = MarkerCapture(RATE, ("TIP", "BUTT"), np.stack((tip, butt), axis=1))
    write_c3d(tmp_path / "take.c3d", capture, units="mm")
    write_csv(tmp_path / "take.csv", capture, units="mm")
    write_bvh(tmp_path / "take.bvh", stick_bvh(tip, butt), units="cm", up_axis="y")
    identity = dict(head_normal=[0, 0, 1], head_center=drum.center, shoulder=character.root_position, scale=1.0,
                    cutoff=None, character=character, drum=drum)
    refs = [
        import_mocap_report(tmp_path / "take.c3d", tip="TIP", butt="BUTT", **identity)[0],
        import_mocap_report(tmp_path / "take.csv", tip="TIP", butt="BUTT", units="mm", time_column="time", **identity)[0],
        import_mocap_report(tmp_path / "take.bvh", tip="stick:end", butt="stick", units="cm", **identity)[0],
    ]
    for ref in refs:
        # away from the approach lines through the head the tips are the captured ones (these strikes lie on the
        # head plane: their level shift is nil)
        captured = np.all([line_weight(ref.time, t) == 0.0 for t in ref.strikes.time], axis=0)
        assert captured.mean() > 0.4
        np.testing.assert_allclose(ref.tip[captured, 0], tip[captured], atol=POSITION_TOLERANCE)
        np.testing.assert_allclose(ref.q, refs[0].q, atol=ANGLE_TOLERANCE)
        assert ref.strikes.count == impacts.size
        assert np.abs(ref.strikes.time - impacts).max() <= 1.0 / RATE
        np.testing.assert_allclose(ref.strikes.time, refs[0].strikes.time, atol=1e-3)
        assert np.abs(ref.strikes.position[:, 2] - drum.center[2]).max() < 1e-9  # on the head plane
    # a reference saved and loaded is the same
    wpc.save_reference(refs[0], tmp_path / "ref.npz")
    back = wpc.load_reference(tmp_path / "ref.npz")
    np.testing.assert_array_equal(back.q, refs[0].q)
    assert back.meta["alignment"]["scale"] == 1.0


def test_capture_problems_surface_through_import_mocap(tmp_path):
    """Through import_mocap a long gap, mm read as m and a missing marker are UserErrors naming the file,
    frames and marker; a short NaN run is filled with a MocapWarning naming its frames."""
    character, drum = wpc.load_character(), load_drum("snare")
    tip, butt, _ = played(character, drum, count=3)
    positions = np.stack((tip, butt), axis=1)
    options = dict(tip="TIP", butt="BUTT", shoulder=character.root_position, character=character, drum=drum)

    def write(name, values, **kw):
        path = tmp_path / name
        write_c3d(path, MarkerCapture(RATE, ("TIP", "BUTT"), values), **kw)
        return path

    holed = positions.copy()
    holed[100:130, 0] = np.nan
    with pytest.raises(UserError, match=r"long\.c3d.*'TIP'.*frames 100–129"):
        import_mocap_report(write("long.c3d", holed), **options)
    with pytest.raises(UserError, match=r"mm\.c3d.*pass units='mm'"):
        import_mocap_report(write("mm.c3d", positions * 1000.0, units="m"), **options)
    with pytest.raises(UserError, match=r"cols\.c3d: no marker 'TIPP'\. Did you mean 'TIP'"):
        import_mocap_report(write("cols.c3d", positions), **{**options, "tip": "TIPP"})
    short = positions.copy()
    short[60:63, 1] = np.nan
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ref, _ = import_mocap_report(write("short.c3d", short), **options)
    assert any(issubclass(w.category, MocapWarning) and "frames 60–62" in str(w.message) for w in caught)
    assert np.isfinite(ref.q).all()


def test_sphere_fit_recovers_the_shoulder_of_arm_strokes():
    """For strokes made at the shoulder (elbow, forearm and wrist held), the butt path's best sphere is
    centred on the shoulder within 1 mm."""
    character = wpc.load_character(stature=1.6)
    t = np.arange(250) / RATE
    q = np.tile(character.q_rest, (t.size, 1))
    q[:, 0] += 0.4 * np.sin(2 * np.pi * 2.0 * t)
    q[:, 1] += 0.2 * np.sin(2 * np.pi * 1.3 * t + 0.5)
    butt = wpc.forward_kinematics(character, q).butt[:, 0]
    centre, radius, residual = fit_sphere(butt)
    assert np.linalg.norm(centre - character.root_position) < 1e-3
    assert residual < 1e-4


def test_foreign_capture_is_aligned_and_the_hybrid_run_strikes_every_captured_stroke(tmp_path):
    """A smaller performer (1.60 m) captured in another studio (turned 35°, moved 1.4 m, 0.3 mm noise,
    millimetres) is aligned within tolerance; the retargeted tips meet the intended head points within
    1 mm; and the hybrid run strikes the head once per captured stroke within 20 ms and 1 cm."""
    performer, character, drum = wpc.load_character(stature=1.60, body_mass=55.0), wpc.load_character(), load_drum("snare")
    ratio = 1.60 / 1.74
    their_drum = drum.with_(center=performer.root_position + ratio * (drum.center - character.root_position))
    tip, butt, impacts = played(performer, their_drum)
    yaw = np.radians(35.0)
    turn = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    offset = np.array([1.2, -0.7, 0.3])
    points = np.stack((tip, butt, np.broadcast_to(performer.root_position, tip.shape)), axis=1) @ turn.T + offset
    points += np.random.default_rng(1).normal(0.0, NOISE, points.shape)
    write_c3d(tmp_path / "foreign.c3d", MarkerCapture(RATE, ("TIP", "BUTT", "SHOULDER"), points), units="mm")
    ref, report = import_mocap_report(tmp_path / "foreign.c3d", tip="TIP", butt="BUTT", shoulder_marker="SHOULDER",
                                      character=character, drum=drum)

    # alignment: the studio's turn undone, the size ratio found, the strikes found
    angle = np.degrees(np.arccos(np.clip((np.trace(report.rotation @ turn) - 1.0) / 2.0, -1.0, 1.0)))
    assert angle < 1.5
    assert report.scale == pytest.approx(1.0 / ratio, rel=0.03)
    assert report.head_normal @ [0.0, 0.0, 1.0] > np.cos(np.radians(1.0))
    assert report.strike_time.size == impacts.size and np.abs(report.strike_time - impacts).max() <= 1.5 / RATE
    assert report.shoulder_error.max() < 0.03
    # retargeting: at each strike the reference tip is over its intended head point (within 1 mm in the
    # head plane) and one tip radius above it, up to the sampled V's corner (speed x half a frame)
    radius = character.sticks[0].tip_radius
    at_strike = np.stack([np.interp(ref.strikes.time, ref.time, ref.tip[:, 0, k]) for k in range(3)], axis=1)
    offset = drum.head_coordinates(at_strike) - drum.head_coordinates(ref.strikes.position)
    assert np.linalg.norm(offset[:, :2], axis=1).max() < HIT_TOLERANCE
    assert np.all(np.abs(offset[:, 2] - radius) < HIT_TOLERANCE + ref.strikes.velocity * 0.5 / RATE)
    r = np.linalg.norm(drum.head_coordinates(ref.strikes.position)[:, :2], axis=1)
    assert r.max() < 0.5 * drum.radius

    # the simulated hybrid run strikes the head at every captured stroke
    wpc.save_reference(ref, tmp_path / "foreign.npz")
    (tmp_path / "run.toml").write_text(
        f'name = "foreign"\n[reference]\nkind = "file"\nfile = "foreign.npz"\n[control]\nmode = "hybrid"\n'
        f"[sim]\nduration = {ref.duration:.3f}\n"
    )
    result = wpc.run_scenario(tmp_path / "run.toml")
    strikes = result.strikes
    assert list(strikes["surface"]) == ["head"] * impacts.size
    assert sorted(strikes["intended"]) == list(range(impacts.size))
    assert np.abs(strikes["time_error"]).max() < STRIKE_TIME_TOLERANCE
    assert strikes["position_error"].max() < STRIKE_POSITION_TOLERANCE


def test_cli_prints_a_mocap_warning_as_one_line_naming_the_file(tmp_path, capsys):
    """`import-mocap` of a capture with a short gap says so on one `warning:` line that names the
    file, not as a raw Python warning with its category, source path and source line."""
    character, drum = wpc.load_character(), load_drum("snare")
    tip, butt, _ = played(character, drum, count=3)
    positions = np.stack((tip, butt), axis=1)
    positions[60:63, 1] = np.nan
    path = tmp_path / "short.c3d"
    write_c3d(path, MarkerCapture(RATE, ("TIP", "BUTT"), positions))
    shoulder = ",".join(f"{x:.6f}" for x in character.root_position)
    assert main(["import-mocap", str(path), "--tip", "TIP", "--butt", "BUTT", "--shoulder", shoulder,
                     "--out", str(tmp_path / "short.npz"), "--quiet"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    gap = [line for line in lines if "frames 60–62" in line]
    assert len(gap) == 1 and gap[0].startswith(f"warning: {path}") and "MocapWarning" not in gap[0], lines
    assert not any("warnings.warn" in line or line.startswith(" ") for line in lines), lines
