"""Streaming kit sound: the kit's modal models advanced block by block, strikes added as they come
(the live mode, docs/live.md).

:func:`~warp_percussion.sound.kit.render_kit` makes a take's sound from all its strikes at once; a
:class:`KitStream` makes the same sound as it is played: each piece's modes carry their complex
amplitudes ``z`` (:mod:`~warp_percussion.sound.modalbank`'s notation) from one call of
:meth:`KitStream.render` to the next, and the output of a span of ``L`` samples is
``Re((readout · z) @ P)`` with ``P[m, k] = e^{s_m k / fs}``, then ``z ← z e^{s L / fs}``: the work per
audio block is fixed by the modes still audible, whatever the strikes' tails. A strike added with
:meth:`KitStream.add` (at or before the stream's next sample) contributes its exact zero-order-hold
contact response sample by sample while its force lasts and its free decay from the first sample after
the contact: the same response as the offline renderer. Per-block states (the hi-hat's closure, a
choke, the pitch glide) change on the offline grid of :data:`~warp_percussion.sound.modalbank.BLOCK`
samples; a strike's glide and closure take effect from its onset's block, or from the stream's next
sample when that block has begun.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from .kit import (
    AUDIBLE,
    CLOSURE_STEPS,
    GLIDE_BLOCKS,
    GLIDE_MAX,
    GLIDE_STEP,
    KIT_GAIN,
    KitStrikes,
    PieceSound,
    force_rate_of_change,
    glide_coefficient,
    wire_noise,
)
from .mix import pan_gains
from .modalbank import BLOCK, contact_integrals

__all__ = ["KitStream"]

_DIRECT = 1 << 16
"""Length of each piece's ring of direct samples (contacts, clicks): how far ahead of the stream [samples]
a strike may start."""


class KitStream:
    """The kit's stereo sound, made as it is played.

    Args:
        sounds: One sound model per piece (as :func:`~warp_percussion.sound.kit.render_kit`).
        pan: Pan of each piece in [−1, +1], shape (pieces,).
        sample_rate: [Hz].
        gain: Full-scale units per signal unit [s/m].
    """

    def __init__(self, sounds: list[PieceSound], pan: np.ndarray, *, sample_rate: int, gain: float = KIT_GAIN):
        self.sample_rate, self.gain = int(sample_rate), float(gain)
        self.sides = pan_gains(pan)
        self.pieces = [_PieceStream(s, sample_rate, AUDIBLE / gain) for s in sounds]
        self.sample = 0

    def reset(self) -> None:
        """Silence, at sample 0."""
        self.sample = 0
        for p in self.pieces:
            p.reset()

    def add(self, strikes: KitStrikes, scale: np.ndarray | None = None) -> None:
        """Strikes to sound (onsets [s] on the stream's clock, sample 0 at time 0), each scaled by
        ``scale`` (k,) [×] (default 1). A strike's samples before the stream's next one are lost."""
        scale = np.ones(strikes.count) if scale is None else np.asarray(scale, np.float64)
        for i in np.argsort(strikes.time, kind="stable"):
            self.pieces[int(strikes.piece[i])].add(strikes, int(i), float(scale[i]), self.sample)

    def render(self, count: int) -> np.ndarray:
        """The next ``count`` samples of the mix, (count, 2) float64 (not clipped)."""
        out = np.zeros((2, count))
        for p, piece in enumerate(self.pieces):
            mono = piece.render(self.sample, count)
            if mono is not None:
                out += (self.gain * self.sides[p])[:, None] * mono[None, :]
        self.sample += count
        return out.T

    def snapshot(self) -> dict:
        """A copy of the stream's state (:meth:`restore` returns to it)."""
        return {"sample": self.sample, "pieces": [p.snapshot() for p in self.pieces]}

    def restore(self, state: dict) -> None:
        self.sample = state["sample"]
        for p, s in zip(self.pieces, state["pieces"]):
            p.restore(s)


class _PieceStream:
    """One piece's modes (longest-lived first), their amplitudes, the events still to come and a ring of
    direct samples."""

    def __init__(self, sound: PieceSound, sample_rate: int, floor: float):
        modes = sound.modes(sample_rate)
        order = np.argsort(-modes.bank.decay_time, kind="stable")
        self.sound, self.modes, self.order, self.rate, self.floor = sound, modes, order, float(sample_rate), floor
        bank = modes.bank
        self.readout = bank.readout[:, order]
        self.loudness = np.abs(self.readout).max(axis=0)
        self.mass = bank.modal_mass[order]
        self.decay_time = bank.decay_time[order]
        self.frequency = bank.frequency[order]
        self.channels = self.readout.shape[0]
        self.factors = {0: np.ones(order.size), -1: np.maximum(1.0, self.decay_time / sound.choke_decay_time)}
        if sound.closed_decay_time is not None:
            ratio = sound.plate.decay_time / sound.closed_decay_time
            self.factors.update({1 + c: np.full(order.size, ratio ** (c / CLOSURE_STEPS))
                                 for c in range(CLOSURE_STEPS + 1)})
        self.batter = np.flatnonzero(modes.glide_weight[order] > 0) if sound.glide > 0 and sound.head else np.zeros(0, int)
        if self.batter.size:
            self.glide_coefficient = glide_coefficient(sound)
            self.glide_weight = modes.glide_weight[order][self.batter]
            self.fade = np.exp(-2.0 * BLOCK / (sample_rate * self.decay_time[self.batter]))
        self.wired = sound.wires > 0 and self.channels > 1
        if self.wired:
            self.noise = wire_noise(sound.name, sound.wire_band, float(sample_rate))
            self.smooth = 1.0 - math.exp(-1.0 / (0.001 * sample_rate))
        glides = range(int(np.rint(GLIDE_MAX / GLIDE_STEP)) + 1) if self.batter.size else [0]
        self.tables = {(level, glide): np.exp(np.outer(self._poles(level, glide), np.arange(BLOCK + 1) / self.rate))
                       for level in self.factors for glide in glides}
        """``e^{s_m k / fs}`` for ``k ≤ BLOCK`` in each state (decay level, glide level), (modes, BLOCK + 1):
        built before the stream starts."""
        self.reset()

    def reset(self) -> None:
        self.z = np.zeros(self.order.size, np.complex128)
        self.live = 0  # modes z[live:] are silent
        self.level = 0 if self.sound.closed_decay_time is None else 1  # decay level (kit._damping's)
        self.energy = np.zeros(self.batter.size)  # each batter mode's glide energy
        self.glide = 0  # the glide level in force (kit._glide's: set at a strike and every GLIDE_BLOCKS blocks)
        self.events: list[tuple[int, int, str, object]] = []  # (sample, order, kind, payload), sorted
        self.direct = np.zeros((self.channels, _DIRECT))
        self.direct_end = 0  # the direct ring holds samples up to here
        self.wire_state = np.zeros(2)  # the wires' smoothed |v|, |a|
        self.last_velocity = 0.0
        self.count = 0

    def snapshot(self) -> dict:
        return {k: _copy(getattr(self, k)) for k in _STATE}

    def restore(self, state: dict) -> None:
        for k, v in state.items():
            setattr(self, k, _copy(v))

    # -- states --------------------------------------------------------------------------------------

    def _glide_level(self, energy: np.ndarray) -> int:
        if not self.batter.size:
            return 0
        delta = min(self.glide_coefficient * float(self.glide_weight @ energy), GLIDE_MAX)
        return int(np.rint(delta / GLIDE_STEP))

    def _poles(self, level: int, glide: int) -> np.ndarray:
        return -self.factors[level] / self.decay_time + 2j * np.pi * self.frequency * (1.0 + glide * GLIDE_STEP)

    # -- strikes -------------------------------------------------------------------------------------

    def add(self, strikes: KitStrikes, i: int, scale: float, now: int) -> None:
        """Strike ``i`` of ``strikes`` from stream sample ``now`` on: its direct samples into the ring, its
        state changes and free-decay amplitude as events."""
        rate, onset = self.rate, float(strikes.time[i])
        block_start = max(int(onset * rate) // BLOCK * BLOCK, now)
        level = 0 if self.sound.closed_decay_time is None else 1 + int(np.rint(strikes.closure[i] * CLOSURE_STEPS))
        self._event(block_start, "level", level)  # a hand's grip released, the hi-hat's pedal read
        gain = self.modes.strike_gains(strikes.radius[i : i + 1], strikes.angle[i : i + 1], strikes.zone[i : i + 1],
                                       self.sound.listener_azimuth)[0, self.order] * scale
        force = strikes.force[i]
        nonzero = np.flatnonzero(force)
        window = int(nonzero[-1]) + 1 if nonzero.size else 1
        force, fr = force[:window], strikes.force_rate
        energy = self._energy_at(now, block_start)
        if self.batter.size:  # the glide's kick: each batter mode's displacement from the contact's spectrum
            pole = self._poles(0, 0)[self.batter]
            drive = np.abs(contact_integrals(pole[None], force[None], fr)[0][0])
            kick = 0.5 * (np.abs(gain[self.batter]) * drive / (self.mass[self.batter] * np.abs(pole))) ** 2
            energy = energy + kick
            self._event(block_start, "kick", kick)
        glide = self._glide_level(energy)
        pole = self._poles(level, glide)
        coefficient = (1.0 + 1j * -pole.real / pole.imag) / self.mass * gain
        total, partial = contact_integrals(pole[None], force[None], fr)
        total, partial = total[0], partial[0]
        coefficient = np.where(np.abs(coefficient * total) * self.loudness >= self.floor, coefficient, 0.0)
        first = int(math.ceil(onset * rate))  # the first sample in the contact
        end = int(math.ceil((onset + window / fr) * rate))  # the first after it
        n = np.arange(max(first, now), end)
        if n.size:  # v(n) = Re Σ readout c (D_k e^{s τ} − F_k / s), τ = n / fs − onset in force sample k
            k = np.minimum(((n / rate - onset) * fr).astype(np.int64), window - 1)
            table = self.tables[level, glide]  # e^{s j / fs}: e^{s τ} from the first sample's
            grow = np.exp(pole * (n[0] / rate - onset))[None, :] * _table_powers(table, n.size)
            z = coefficient * partial[k] * grow
            hold = (self.readout @ (coefficient / pole)).real  # (channels,)
            self._direct(n[0], (z @ self.readout.T).real.T - hold[:, None] * force[k][None, :])
        inject = max(end, now)
        self._event(inject, "amplitude", coefficient * total * np.exp(pole * (inject / rate - onset)))
        if self.sound.click > 0:
            first, change = force_rate_of_change(strikes.time[i : i + 1], strikes.force[i : i + 1], fr, rate)
            start = int(first[0])
            click = self.sound.click * scale * change[0, max(now - start, 0):]
            direct = np.zeros((self.channels, click.shape[0]))
            direct[0] = click
            self._direct(max(start, now), direct)
        choke = float(strikes.choke[i])
        self.events = [e for e in self.events if e[2] != "choke"]  # a new strike releases the grip
        if math.isfinite(choke):
            self._event(max(int(math.ceil(choke * rate / BLOCK)) * BLOCK, now), "choke", None)

    def _event(self, sample: int, kind: str, payload) -> None:
        self.count += 1  # unique: the order of two events at one sample (tuples never compare past it)
        bisect.insort(self.events, (sample, self.count, kind, payload))

    def _energy_at(self, now: int, sample: int) -> np.ndarray:
        """The glide energies at ``sample``'s block (from stream sample ``now``) with the kicks pending before it."""
        energy = self.energy * self.fade ** (sample // BLOCK - now // BLOCK) if self.batter.size else self.energy
        for at, _, kind, kick in self.events:
            if kind == "kick" and at <= sample:
                energy = energy + kick
        return energy

    def _direct(self, start: int, samples: np.ndarray) -> None:
        count = samples.shape[1]
        idx = np.arange(start, start + count) % _DIRECT
        self.direct[:, idx] += samples
        self.direct_end = max(self.direct_end, start + count)

    # -- rendering -------------------------------------------------------------------------------------

    def render(self, start: int, count: int) -> np.ndarray | None:
        """The piece's radiated velocity [m/s] over samples ``[start, start + count)``, (count,); None if silent."""
        if not (self.live or self.events or self.direct_end > start):
            if self.batter.size:
                self.energy *= self.fade ** ((start + count) // BLOCK - start // BLOCK)
                self.glide = self._glide_level(self.energy)
            return None
        out = np.zeros((self.channels, count))
        at, end = start, start + count
        while at < end:
            while self.events and self.events[0][0] <= at:
                self._apply(self.events.pop(0), at)
            stop = min(end, (at // BLOCK + 1) * BLOCK, self.events[0][0] if self.events else end)
            length = stop - at
            live = self.live
            if live:
                table = self.tables[self.level, self.glide]
                weighted = self.readout[:, :live] * self.z[None, :live]
                out[:, at - start : stop - start] = (weighted @ table[:live, :length]).real
                self.z[:live] *= table[:live, length]
            at = stop
            if at % BLOCK == 0:
                if live:  # the modes fallen below the floor leave (the longest-lived last)
                    alive = np.flatnonzero(np.abs(self.z[:live]) * self.loudness[:live] >= self.floor)
                    self.live = int(alive[-1]) + 1 if alive.size else 0
                    self.z[self.live :] = 0.0
                if self.batter.size:  # the glide's energy fades block by block
                    self.energy *= self.fade
                    if at // BLOCK % GLIDE_BLOCKS == 0:
                        self.glide = self._glide_level(self.energy)
        if self.direct_end > start:
            idx = np.arange(start, end) % _DIRECT
            out += self.direct[:, idx]
            self.direct[:, idx] = 0.0
        mono = out[0]
        if self.wired:
            mono = mono + self.sound.level * self._wires(out[1], start)
        return mono

    def _apply(self, event, at: int) -> None:
        _, _, kind, payload = event
        if kind == "amplitude":
            self.z = self.z + payload
            started = np.flatnonzero(self.z)
            self.live = int(started[-1]) + 1 if started.size else 0
        elif kind == "kick":
            self.energy = self.energy + payload
            self.glide = self._glide_level(self.energy)
        elif kind == "level":
            self.level = payload
        else:  # choke: held until the next strike's level event
            self.level = -1

    def _wires(self, snare_side: np.ndarray, start: int) -> np.ndarray:
        """:func:`~warp_percussion.sound.kit._wires` continued from the last call (the same envelope filter,
        the noise table at the same samples)."""
        from scipy import signal

        acceleration = np.diff(snare_side, prepend=self.last_velocity) * self.rate
        self.last_velocity = float(snare_side[-1])
        a = self.smooth
        envelope, self.wire_state = signal.lfilter([a], [1.0, a - 1.0], np.abs(np.stack([snare_side, acceleration])),
                                                   axis=1, zi=self.wire_state[:, None] * (1.0 - a))
        self.wire_state = self.wire_state[:, 0] / (1.0 - a)
        drive = envelope[0] * np.maximum(1.0 - self.sound.wire_gate / np.maximum(envelope[1], 1e-30), 0.0)
        noise = self.noise[np.arange(start, start + snare_side.shape[0]) % self.noise.shape[0]]
        return self.sound.wires * drive * noise


def _table_powers(table: np.ndarray, count: int) -> np.ndarray:
    """``e^{s j / fs}`` for ``j < count`` from a state's table (modes, BLOCK + 1), shape (count, modes)
    (not :func:`~.modalbank._powers`'s doubling, which rounds differently)."""
    out = np.empty((count, table.shape[0]), np.complex128)
    step = np.ones(table.shape[0], np.complex128)
    for first in range(0, count, BLOCK):
        m = min(BLOCK, count - first)
        out[first : first + m] = step[None, :] * table[:, :m].T
        step = step * table[:, BLOCK]
    return out


def _copy(value):
    """A copy of one of a piece's state values (:data:`_STATE`): arrays copied, the events list shallow (its
    entries are never changed in place)."""
    return value.copy() if isinstance(value, np.ndarray) else list(value) if isinstance(value, list) else value


_STATE = ("z", "live", "level", "energy", "glide", "events", "direct", "direct_end", "wire_state", "last_velocity", "count")
