"""Where a strike's force window and its sound start, to the sample, against the kernel's onset.

Sums, peaks, lengths and silence before an onset all survive a shift of everything by a sub-step;
these tests pin the first samples instead. The runs are ``tests/sim/recorded_runs.py``'s (two
hands, every 1 ms step recorded):

* the onset is the surface crossing inside the strike's first contact (sub-)step, at most a
  (sub-)step before it (kernels/events.py); the window starts at that first contact sub-step;
* one sub-step per step: every step the kernel takes is a recorded frame, so each window sample
  ``i`` is the recorded normal force of the first contact frame ``+ i``, and the Hunt–Crossley law evaluated
  on the recorded tip (its depth, and its speed from the recorded joint speeds through forward
  kinematics) predicts every sample, the first included;
* ten sub-steps per step: the recorded frames fall on every tenth window sample, at
  ``(k·dt − s)·force_rate`` exactly, ``s`` the grid sub-step at most one sub-step after the onset;
* the sound of that run (:func:`warp_percussion.outputs.audiofiles.render_run`) against the head's
  modes driven by the windows in closed form: sample ``n`` is the modal velocity at ``n / fs``
  (:func:`warp_percussion.sound.synthesis.synthesize_modes`), the first nonzero one the first
  sample after the onset.
"""

import numpy as np
import pytest
from scipy.special import jv

from tests.sim.recorded_runs import two_hands_run
from tests.sim.test_strike_columns import EPSILON
from warp_percussion.bodies.drum import effective_stiffness
from warp_percussion.bodies.membrane import mode_table
from warp_percussion.outputs import audiofiles
from warp_percussion.sim.kinematics import forward_kinematics

FS = 48000
"""Audio rate [Hz]: not a multiple of the 10 kHz force rate, so onsets fall between samples."""
EARLY = 0.006
"""Length [s] of the sound compared with the closed form after each onset."""


def strike_frames(result, row):
    """The strike's first frame in contact (one step per frame: the first with a force from the
    onset's step on, at most a step after the onset) and the normal force [N] of every recorded
    frame, for its hand."""
    drum = result.drums[row.variant]
    dt = result.info["dt"]
    force_n = result.trajectories["contact_force"][row.variant, :, row.hand] @ drum.normal
    start = int(np.floor(row.time / dt + 1e-6))
    first = start + int(np.argmax(force_n[start:] > 0.0))
    assert -1e-6 <= first * dt - row.time <= dt + 1e-6
    return first, force_n


def test_each_window_sample_is_the_recorded_force_from_the_first_contact_frame_on():
    """One sub-step per step: window sample i of every strike is the normal force of its first
    contact frame + i (the first nonzero; none before it), zero after the strike."""
    result = two_hands_run(1)
    assert result.info["force_rate"] == 1.0 / result.info["dt"]
    for s, row in enumerate(result.strikes.itertuples()):
        first, force_n = strike_frames(result, row)
        window = result.strike_forces[s]
        assert force_n[first - 1] == 0.0 < force_n[first]
        assert window[0] > 0.0
        length = int(round(row.duration / result.info["dt"]))
        np.testing.assert_array_equal(window[:length], force_n[first:first + length].astype(np.float32))
        assert not window[length:].any()


def test_each_window_sample_is_hunt_crossley_on_the_recorded_tip():
    """Every sample of every window, from the first on, is k δ^1.5 (1 + c δ̇) with the depth δ of the
    recorded tip sphere below the head plane and its rate from the recorded joint speeds."""
    result = two_hands_run(1)
    trajectories = result.trajectories
    for s, row in enumerate(result.strikes.itertuples()):
        character, drum = result.characters[row.variant], result.drums[row.variant]
        stick = character.sticks[row.hand]
        first, _ = strike_frames(result, row)
        frames = first + np.arange(int(round(row.duration / result.info["dt"])))
        q, qd = (trajectories[key][row.variant, frames].astype(np.float64) for key in ("q", "qd"))
        fk = forward_kinematics(character, np.concatenate([q + EPSILON * qd, q - EPSILON * qd]))
        ahead, behind = np.split(fk.tip[:, row.hand], 2)
        rate = -((ahead - behind) / (2.0 * EPSILON)) @ drum.normal
        centre = trajectories["tip"][row.variant, frames, row.hand].astype(np.float64)
        depth = stick.tip_radius - (centre - drum.center) @ drum.normal
        assert depth.min() > 0.0
        k = float(effective_stiffness(drum.head_stiffness, stick.tip_stiffness))
        law = np.maximum(k * depth**1.5 * (1.0 + drum.head_damping * rate), 0.0)
        window = result.strike_forces[s, :frames.size]
        # float32 tip positions: ≈ 0.1 µm of a ≈ 0.5 mm depth
        np.testing.assert_allclose(window, law, rtol=2e-3, atol=2e-3 * law.max())
        assert window[0] == pytest.approx(law[0], rel=0.02)


def test_sub_stepped_windows_put_the_recorded_frames_where_they_fall():
    """Ten sub-steps per step: each window starts on the sub-step grid at most one sub-step after
    its onset, its first sample is that sub-step's force, and each recorded frame k within the
    strike is window sample (k·dt − start)·force_rate, exactly."""
    result = two_hands_run(10)
    dt, rate = result.info["dt"], result.info["force_rate"]
    assert rate == 10.0 / dt
    for s, row in enumerate(result.strikes.itertuples()):
        window = result.strike_forces[s]
        start = np.ceil(row.time * rate - 1e-3) / rate  # the first grid sub-step at or after the onset
        assert 0.0 <= start - row.time <= 1.0 / rate
        assert window[0] > 0.0
        _, force_n = strike_frames(result, row)
        length = int(round(row.duration * rate))
        frames = np.arange(int(np.ceil(start / dt - 1e-3)), int(np.ceil((start + row.duration) / dt - 1e-3)))
        samples = np.round((frames * dt - start) * rate).astype(int)
        assert frames.size >= 2 and samples[-1] < length and force_n[frames[0] - 1] == 0.0
        np.testing.assert_array_equal(window[samples], force_n[frames].astype(np.float32))
        assert window[length - 1] > 0.0 and not window[length:].any()


def closed_form_velocity(table, listener_azimuth, strikes, force_rate, sample_rate, samples):
    """The radiated signal at audio ``samples``: each mode's velocity in closed form under the load
    the synthesis documents, the exact mean of each window's sample-and-hold force (window sample i
    held over onset + [i, i + 1) / force_rate) over every audio sample [n, n + 1) / fs, held there.
    A load F held over [a, b) adds (F/M)(G(t − a) − G(t − b)) to the modal velocity, with
    G(u) = e^(−σu) sin(ω u) / ω for u > 0 (the integral of the velocity's impulse response); the
    mode is driven with gain −J_m(κ r) cos m(θ − φ)."""
    omega = 2.0 * np.pi * table.frequency[0]
    sigma = 1.0 / table.decay_time[0]
    times = samples / sample_rate

    def held(u):
        u = np.maximum(u, 0.0)[..., None]
        return np.exp(-sigma * u) * np.sin(omega * u) / omega

    total = np.zeros(times.size)
    for onset, r, theta, window in strikes:
        gain = -jv(table.order[0], table.wavenumber[0] * r) * np.cos(table.order[0] * (theta - listener_azimuth))
        first = int(np.floor(onset * sample_rate))
        last = min(int(np.floor((onset + window.size / force_rate) * sample_rate)), samples.max())
        if last < first:
            continue
        n = np.arange(first, last + 1)  # the audio samples its window loads
        edges = np.r_[n, n[-1] + 1] / sample_rate - onset  # [s] after the onset
        # ∫ of the held force from the onset to each edge [N·s], and its mean over each audio sample [N]
        impulse = np.clip(edges[:, None] * force_rate - np.arange(window.size), 0.0, 1.0) @ window / force_rate
        load = np.diff(impulse) * sample_rate
        u = times[:, None] - n[None, :] / sample_rate
        response = held(u) - held(u - 1.0 / sample_rate)  # (time, audio sample, mode)
        total += np.einsum("tnm,n->tm", response, load) @ (table.readout[0] * gain / table.modal_mass[0])
    return total


def test_the_sound_starts_the_sample_after_each_onset_and_follows_its_window():
    """The rendered sound of each variant is silent up to its first onset's sample and sounds at
    the next one, and for 6 ms after every onset it is the closed-form response of the head's
    modes to the windows within 1e-5 of its peak (it agrees to ≈ 1e-7; the sound a sub-step, 100 µs,
    later differs by ≈ 30 % of the peak, 10 µs later by ≈ 3 %)."""
    result = two_hands_run(10)
    membranes = audiofiles.run_membranes(result, modes=6)
    signal = audiofiles.render_run(result, membranes=membranes, sample_rate=FS, tail=0.05, device="cpu")
    azimuth = result.scenario.audio.listener_azimuth
    table = result.strikes
    for v in range(result.variant_count):
        rows = table[(table["variant"] == v) & (table["surface"] == "head")]
        first = int(np.floor(rows["time"].iloc[0] * FS)) + 1  # the first sample strictly after the onset
        assert not signal[v, :first].any() and signal[v, first] != 0.0
        strikes = [(row.time, row.r, row.theta, result.strike_forces[i]) for i, row in zip(rows.index, rows.itertuples())]
        modes = mode_table(membranes[v], 1)
        for onset in rows["time"]:
            n = np.floor(onset * FS).astype(int) + 1 + np.arange(int(EARLY * FS))
            expected = closed_form_velocity(modes, azimuth, strikes, result.info["force_rate"], FS, n)
            np.testing.assert_allclose(signal[v, n], expected, rtol=0, atol=1e-5 * np.abs(expected).max())
