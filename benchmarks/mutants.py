"""Mutation check: plant known physics and bookkeeping bugs one at a time and see which the tests catch.

Each mutant replaces one exact piece of source text (found exactly once) in a temporary copy of the
repository (the tracked and untracked, not ignored, files), then runs the tests meant to catch it
there. A mutant whose tests still pass *survived*: the suite cannot tell that bug from the real
code. Before the mutants, the same tests run on the unchanged copy (they must pass, or a "catch"
would mean nothing). Add a mutant with each new feature.

Run: ``python benchmarks/mutants.py [--only NAME_PART ...] [--list] [--no-baseline]``. Prints one
line per mutant, with the seconds it took: *caught* (an assertion of its tests failed), *SURVIVED*
(they passed) or *broken* (they stopped on another error, e.g. the mutant did not compile: that
proves nothing, fix the mutant); exits 1 unless every mutant was caught. Mutated step kernels compile into the shared Warp kernel cache (a few minutes each on
two CPU cores the first time).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    """One planted bug: ``old`` replaced by ``new`` in ``path``; ``tests`` are pytest arguments."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


CONTACT_TIMING = ("tests/sim/test_contact.py", "-k", "contact_interval or first_and_last")
ARM_CONTACT = ("tests/sim/test_contact.py", "-k", "effective_mass")
OBLIQUE = ("tests/sim/test_contact.py", "-k", "oblique")
CLAIM = ("tests/outputs/test_claim.py", "-k", "pinned or start")
STRIKE_COLUMNS = ("tests/sim/test_strike_columns.py",)
WINDOW_TIMING = ("tests/sim/test_timing_exact.py", "-k", "window")
ONSET = ("tests/kernels/test_onset_interpolation.py",)
SOUND_TIMING = ("tests/sim/test_timing_exact.py", "-k", "sound")
EDIT_EFFECTS = ("tests/gestures/test_edit_effects.py",)
MOVING_HEAD = ("tests/sim/test_moving_head.py",)
MIDI_TIMES = ("tests/score/test_midi.py",)
PLAY_CHECKS = ("tests/pipeline/test_play_mutants.py",)

MUTANTS = (
    Mutant("strike time +1 ms", "warp_percussion/sim/strikes.py",
           '"time": e["onset"].astype(np.float64),', '"time": e["onset"].astype(np.float64) + 0.001,', CONTACT_TIMING),
    Mutant("strike time +10 ms", "warp_percussion/sim/strikes.py",
           '"time": e["onset"].astype(np.float64),', '"time": e["onset"].astype(np.float64) + 0.010,', CONTACT_TIMING),
    Mutant("contact torque Jᵀf on the last joint only", "kernels/step.py",
           "                                    for i in range(wp.static(n)):\n"
           "                                        tau_contact[i] = tau_contact[i] + wp.dot(jac_t[i], f)\n",
           "                                    for i in range(wp.static(n)):\n"
           "                                        if wp.static(i == n - 1):\n"
           "                                            tau_contact[i] = tau_contact[i] + wp.dot(jac_t[i], f)\n",
           ARM_CONTACT),
    Mutant("Coulomb friction removed", "kernels/contact.py",
           "    return f_n * normal - scale * slip\n", "    return f_n * normal\n", OBLIQUE),
    Mutant("implicit h²·Ks term dropped", "kernels/step.py",
           "\n                               + sub_dt * sub_dt * joint_ks[v, i])", ")", ("tests/sim/test_dynamics.py", "-k", "stiff")),
    Mutant("impact velocity = speed magnitude", "kernels/step.py",
           "approach[hand, p] = -wp.dot(tip_velocity, normal)", "approach[hand, p] = wp.length(tip_velocity)", OBLIQUE),
    Mutant("forearm mass x2", "warp_percussion/bodies/character.py",
           'fore_len, fore_mass, fore_com, fore_inertia = segment("forearm", p["forearm_scale"])\n',
           'fore_len, fore_mass, fore_com, fore_inertia = segment("forearm", p["forearm_scale"])\n'
           "    fore_mass = 2.0 * fore_mass\n", ("tests/bodies/test_anthropometry.py",)),
    Mutant("IK damping μ instead of μ²", "kernels/control.py",
           "jjt + damping * damping * wp.identity(3, dtype=float)", "jjt + damping * wp.identity(3, dtype=float)",
           ("tests/sim/test_simulator.py", "-k", "nullspace")),
    Mutant("null-space pull sign flipped", "kernels/control.py",
           "pull[i] = nullspace_gain * (q_rest[i] - q[i])", "pull[i] = nullspace_gain * (q[i] - q_rest[i])",
           ("tests/sim/test_simulator.py", "-k", "nullspace")),
    Mutant("Hunt–Crossley force linear in depth (not δ^1.5)", "kernels/contact.py",
           "stiffness * depth * wp.sqrt(depth) * (1.0 + damping * depth_rate)",
           "stiffness * depth * (1.0 + damping * depth_rate)", ("tests/sim/test_contact.py", "-k", "hunt_crossley")),
    Mutant("runs start at the reference's first angles, in contact or not", "warp_percussion/pipeline/run.py",
           "q0 = start_postures(model, characters, references, reference_index, drums)",
           "q0 = np.stack([references[k].q[0] for k in reference_index])", CLAIM),
    Mutant("extra strikes not counted", "warp_percussion/pipeline/run.py",
           '"extra_strikes": counts - matched_counts,', '"extra_strikes": 0 * counts,', CLAIM),
    Mutant("missed strikes not counted", "warp_percussion/pipeline/run.py",
           '"missed_strikes": intended - matched_counts,', '"missed_strikes": 0 * intended,', CLAIM),
    Mutant("resume keeps a killed writer's partial files", "warp_percussion/outputs/dataset.py",
           "                    stale.unlink()\n", "                    pass\n",
           ("tests/outputs/test_dataset.py", "-k", "inside_a_write")),
    Mutant("strike window not halved between close strikes", "warp_percussion/sim/strikes.py",
           "        np.minimum.at(window, group_of[1:][same], 0.5 * spacing[same])\n", "        pass\n",
           ("tests/sim/test_strike_matching.py", "-k", "half_the_spacing")),
    Mutant("membrane head not reset", "warp_percussion/sim/simulator.py",
           "            self.head_state.zero_()\n", "            pass\n", ("tests/sim/test_simulator.py", "-k", "reset")),
    Mutant("contact cull 20 µm short of the reach", "kernels/contact.py",
           "    reach = reach + 1.0e-6\n", "    reach = reach - 2.0e-5\n", ("tests/sim/test_contact.py", "-k", "out_of_reach")),
    Mutant("rehearsal decided for the whole batch", "warp_percussion/pipeline/run.py",
           "if known[k] and rehearses(s) else 0", "if any(known) and rehearses(s) else 0",
           ("tests/mocap/test_captured_gestures.py", "-k", "rehearsals")),
    Mutant("BVH joints written with only their own rotation axes", "warp_percussion/mocap/bvh.py",
           "channels, angles = _three_axis_rotations(*_relabel_channels(capture.channels, capture.angles, c_inverse))",
           "channels, angles = _relabel_channels(capture.channels, capture.angles, c_inverse)",
           ("tests/mocap/test_foreign_files.py", "-k", "our_bvh")),
    # issue 26: every column of the strike table against an independent path, and sample-exact timing
    Mutant("strike radius from x alone", "warp_percussion/sim/strikes.py",
           '"r": np.hypot(x, y),', '"r": np.abs(x),', STRIKE_COLUMNS),
    Mutant("strike azimuth measured from the v axis", "warp_percussion/sim/strikes.py",
           '"theta": np.arctan2(y, x),', '"theta": np.arctan2(x, y),', STRIKE_COLUMNS),
    Mutant("velocity ratio inverted", "warp_percussion/sim/strikes.py",
           'table["velocity_ratio"] = table["velocity"].to_numpy() / intended_velocity',
           'table["velocity_ratio"] = intended_velocity / table["velocity"].to_numpy()', STRIKE_COLUMNS),
    Mutant("force window one sample late", "kernels/events.py",
           "sample = int((time - (e.onset + e.lead)) * force_rate + 0.5)",
           "sample = int((time - (e.onset + e.lead)) * force_rate + 1.5)", WINDOW_TIMING),
    Mutant("onset at the first contact sub-step (not interpolated)", "kernels/events.py",
           "e.onset = time - lead", "e.onset = time", ONSET),
    Mutant("onset interpolated by twice the depth", "kernels/events.py",
           "lead = wp.min(wp.max(depth, 0.0) / approach_speed, h)",
           "lead = wp.min(2.0 * wp.max(depth, 0.0) / approach_speed, h)", ONSET + STRIKE_COLUMNS),
    Mutant("sound onsets rounded to the nearest audio sample", "warp_percussion/sound/synthesis.py",
           "sample = np.floor(time * sample_rate).astype(np.int64)", "sample = np.round(time * sample_rate).astype(np.int64)",
           SOUND_TIMING),
    Mutant("sound onsets' sub-sample offset dropped", "warp_percussion/sound/synthesis.py",
           "offset = np.clip(time - sample / sample_rate, 0.0,", "offset = np.clip(0.0 * time, 0.0,", SOUND_TIMING),
    # issue 26: each edit's declared effect against the edited path
    Mutant("height edit declares unchanged strike speeds", "warp_percussion/gestures/editing.py",
           "speed = edit.height_scale * edit.speed_scale * f", "speed = edit.speed_scale * f", EDIT_EFFECTS),
    Mutant("speed warp 10 % short at the impact", "warp_percussion/gestures/editing.py",
           "return t + (scale - 1.0) * np.sum(", "return t + 0.9 * (scale - 1.0) * np.sum(", EDIT_EFFECTS),
    Mutant("moved impacts leave the stick's butt behind", "warp_percussion/gestures/editing.py",
           "                for path in sampled:\n                    path += shift\n",
           "                sampled[0] += shift\n", EDIT_EFFECTS),
    # issue 26: a strike on a moving head against scipy's point mass on the head's modes
    Mutant("moving head's velocity left out of the contact", "kernels/modal.py",
           "w_dot += cos_part * q[1] + sin_part * q[3]", "w_dot += 0.0 * (cos_part * q[1] + sin_part * q[3])",
           MOVING_HEAD),
    Mutant("membrane 10 % light", "warp_percussion/bodies/membrane.py",
           'return self._column("areal_density")[:, None] * per_mode[None, :]',
           'return 0.9 * self._column("areal_density")[:, None] * per_mode[None, :]', MOVING_HEAD),
    # issue 26: the play headline (score reader, velocity map, sticking, segments, matching)
    Mutant("tempo changes ignored (the first tempo throughout)", "warp_percussion/score/notes.py",
           "return (self._start[i] + (ticks - self.tick[i]) * self.tempo[i]) / self._scale",
           "return ticks * self.tempo[0] / self._scale", MIDI_TIMES),
    Mutant("a note-on of velocity 0 read as a note", "warp_percussion/score/midi.py",
           "return 0 if message.velocity > 0 else 1", "return 0", MIDI_TIMES),
    Mutant("velocity map 4 % fast", "warp_percussion/bodies/kit.py",
           "return self.slowest + (self.fastest - self.slowest) * u**self.exponent",
           "return 1.04 * (self.slowest + (self.fastest - self.slowest) * u**self.exponent)", PLAY_CHECKS),
    Mutant("feet swapped in the sticking", "warp_percussion/performance/sticking.py",
           "RIGHT_HAND, LEFT_HAND, RIGHT_FOOT, LEFT_FOOT = range(4)",
           "RIGHT_HAND, LEFT_HAND, LEFT_FOOT, RIGHT_FOOT = range(4)", PLAY_CHECKS),
    Mutant("a seam's strike counted in both segments", "warp_percussion/pipeline/play.py",
           "(onset < start[:, None] + options.window)", "(onset <= start[:, None] + options.window + options.tail)",
           PLAY_CHECKS),
    Mutant("a strike matched to a note of another piece", "warp_percussion/pipeline/play.py",
           'same = (take.limb[note] == strikes["limb"]) & (take.piece_name[note] == strikes["piece"])',
           'same = take.limb[note] == strikes["limb"]', PLAY_CHECKS),
)
"""The planted bugs, at least those of issue 16's table."""


def source_files() -> list[str]:
    """The repository's files as git sees them (tracked, and untracked but not ignored)."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                            capture_output=True).stdout.decode()
    return [name for name in listed.split("\0") if name and (ROOT / name).is_file()]


def copy_repository(files: list[str], dest: Path) -> None:
    for name in files:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)


def plant(mutant: Mutant, copy: Path) -> None:
    """Apply ``mutant`` to the copy; its text must occur exactly once (else the list is stale)."""
    path = copy / mutant.path
    text = path.read_text()
    if text.count(mutant.old) != 1:
        raise SystemExit(f"mutant {mutant.name!r}: its text occurs {text.count(mutant.old)} times in {mutant.path} "
                         "(expected once); update MUTANTS")
    path.write_text(text.replace(mutant.old, mutant.new))


def run_tests(copy: Path, tests: tuple[str, ...], timeout: float) -> tuple[str, float]:
    """Run ``tests`` in ``copy``: ``"passed"``, ``"failed"`` (an assertion failed: the physics or the
    numbers were wrong) or ``"error: ..."`` (anything else: an exception, a compile error, no
    tests, a timeout), and the seconds taken."""
    env = {**os.environ, "PYTHONPATH": str(copy)}
    start = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests],
                              cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "error: timeout", time.perf_counter() - start
    seconds = time.perf_counter() - start
    if proc.returncode == 0:
        return "passed", seconds
    reasons = [line[1:].strip() for line in proc.stdout.splitlines() if line.startswith("E ")]
    if proc.returncode == 1 and reasons and reasons[0].lower().startswith(("assert", "not equal", "arrays are not")):
        return "failed", seconds
    return f"error: {reasons[0][:60] if reasons else f'pytest status {proc.returncode}'}", seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", default=None, help="run the mutants whose name contains one of these")
    parser.add_argument("--list", action="store_true", help="list the mutants and their tests, run nothing")
    parser.add_argument("--no-baseline", action="store_true", help="skip running the tests on the unchanged copy")
    parser.add_argument("--timeout", type=float, default=1200.0, help="seconds per pytest run (default 1200)")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or any(part in m.name for part in args.only)]
    if args.list:
        for m in chosen:
            print(f"{m.name:60s} {m.path:30s} {' '.join(m.tests)}")
        return 0
    files = source_files()
    failures = 0
    with tempfile.TemporaryDirectory(prefix="mutants-") as tmp:
        if not args.no_baseline:
            base = Path(tmp) / "baseline"
            copy_repository(files, base)
            for tests in dict.fromkeys(m.tests for m in chosen):
                outcome, seconds = run_tests(base, tests, args.timeout)
                print(f"{'baseline':60s} {outcome:>10s} {seconds:7.1f} s  {' '.join(tests)}", flush=True)
                failures += outcome != "passed"
            if failures:
                print("the tests fail on the unchanged code: fix them before judging mutants")
                return 1
        for m in chosen:
            copy = Path(tmp) / "mutant"
            shutil.rmtree(copy, ignore_errors=True)
            copy_repository(files, copy)
            plant(m, copy)
            outcome, seconds = run_tests(copy, m.tests, args.timeout)
            verdict = {"passed": "SURVIVED", "failed": "caught"}.get(outcome, f"broken ({outcome[7:]})")
            failures += outcome != "failed"
            print(f"{m.name:60s} {verdict:>10s} {seconds:7.1f} s  {' '.join(m.tests)}", flush=True)
    print(f"{len(chosen) - failures} of {len(chosen)} planted bugs caught")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
