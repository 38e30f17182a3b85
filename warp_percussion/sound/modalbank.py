"""Block modal synthesis: a bank of damped modes driven by contact forces, at matrix-product speed.

Mode ``m`` of a bank obeys ``x'' + 2σ x' + ω₀² x = g F(t) / M`` (decay rate ``σ = 1/τ`` [1/s], damped
angular frequency ``ω`` [rad/s], modal mass ``M`` [kg], dimensionless strike gain ``g``, force ``F``
[N]), as in :mod:`warp_percussion.kernels.modal`. Its velocity is ``v = Re z`` with the complex
amplitude ``z(t) = c e^{st} ∫₀ᵗ g F(τ) e^{−sτ} dτ``, pole ``s = −σ + iω`` and ``c = (1 + iσ/ω) / M``;
for a sample-and-hold force (sample ``i`` held over ``[i, i + 1) / force_rate``) the integral is
exact in closed form, and once the contact is over ``z`` only turns and shrinks by ``e^{s h}`` per
time ``h``. So the audio is made block by block (:data:`BLOCK` samples): each block's output is
one matrix product ``Re(Z_b @ P)`` of the modes' amplitudes at the block start with
``P[m, k] = e^{s_m k / fs}``, the amplitudes move on by ``e^{s L / fs}`` between blocks, a strike
adds its free decay at the start of the block it begins in, and the samples of that block before
its onset and those of its contact get the exact difference added directly. Nothing is
approximated: the result equals the exact zero-order-hold response of every mode.

The poles may change from block to block (a *state* per block: a hand choking a cymbal, the
hi-hat closing, the pitch glide of a hard drum stroke); the amplitudes carry over unchanged.
Modes a strike leaves below ``floor`` are not started, and a block whose modes are all below it is
not computed.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

__all__ = ["BLOCK", "ModeBank", "contact_integrals", "contact_spectrum", "render_bank"]

BLOCK = 256
"""Samples per synthesis block (5.3 ms at 48 kHz): the time grain of state changes."""

_ROWS = 128
"""Blocks computed by one matrix product (the grain at which dead modes leave it)."""

_STRIKE_CHUNK = 16
"""Strikes whose contact samples are computed together (bounds the temporary arrays)."""


@dataclass(frozen=True)
class ModeBank:
    """The modes of one kit piece.

    Attributes:
        frequency: Damped mode frequencies [Hz], shape (modes,).
        decay_time: Amplitude decay times (1/e) [s], shape (modes,).
        modal_mass: Modal masses [kg], shape (modes,).
        readout: Weight of each mode's velocity in each output channel, shape (channels, modes)
            (channel 0: the radiated sound; further channels: other motions the piece needs, e.g.
            the snare-side head under the wires).
    """

    frequency: np.ndarray
    decay_time: np.ndarray
    modal_mass: np.ndarray
    readout: np.ndarray

    @property
    def mode_count(self) -> int:
        return int(self.frequency.shape[0])

    def poles(self, decay_factor: np.ndarray | float = 1.0, rate: float = 1.0) -> np.ndarray:
        """``s = −σ · decay_factor + iω · rate`` [1/s], shape (modes,) complex128."""
        return -decay_factor / self.decay_time + 2j * np.pi * self.frequency * rate


def _powers(base: np.ndarray, count: int) -> np.ndarray:
    """``base^k`` for ``k < count``, shape (count, *base.shape), by doubling (complex products are far
    cheaper than complex exponentials; the error grows as ``log₂ count`` roundings)."""
    out = np.empty((count,) + base.shape, dtype=np.complex128)
    out[0] = 1.0
    filled, factor = 1, base.astype(np.complex128)
    while filled < count:
        step = min(filled, count - filled)
        out[filled : filled + step] = out[:step] * factor
        filled += step
        factor = factor * factor
    return out


def contact_integrals(pole: np.ndarray, force: np.ndarray, force_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact integrals ``∫ F(τ) e^{−sτ} dτ`` of sample-and-hold contact forces.

    Args:
        pole: Pole of each mode for each strike [1/s], shape (strikes, modes), complex.
        force: Force [N] from each onset, shape (strikes, window).
        force_rate: Rate of the force samples [Hz].

    Returns:
        ``(total, partial)``: the integral over the whole window, shape (strikes, modes), and
        ``D_k = C_k + F_k e^{−s k/fr} / s`` with ``C_k`` the integral up to sample ``k``, shape
        (strikes, window, modes), so that for ``τ`` in sample ``k`` the integral up to ``τ`` is
        ``D_k − F_k e^{−sτ} / s``.
    """
    e = _powers(np.exp(-pole / force_rate), force.shape[1] + 1).transpose(1, 0, 2)
    held = force[:, :, None] / pole[:, None, :]
    cumulative = np.cumsum(held * (e[:, :-1] - e[:, 1:]), axis=1)
    before = cumulative - held * (e[:, :-1] - e[:, 1:])
    return cumulative[:, -1], before + held * e[:, :-1]


def contact_spectrum(pole: np.ndarray, force: np.ndarray, force_rate: float) -> np.ndarray:
    """``∫ F(τ) e^{−sτ} dτ`` over whole sample-and-hold contacts at poles every strike shares: the total
    of :func:`contact_integrals` as one matrix product.

    Args:
        pole: [1/s], shape (modes,), complex.
        force: Force [N] from each onset, shape (strikes, window).
        force_rate: Rate of the force samples [Hz].

    Returns:
        Shape (strikes, modes), complex.
    """
    e = _powers(np.exp(-pole / force_rate), force.shape[1] + 1)  # e^{−s k / fr}, (window + 1, modes)
    return force.astype(np.complex128) @ ((e[:-1] - e[1:]) / pole)


def render_bank(
    bank: ModeBank,
    *,
    gain: np.ndarray,
    onset: np.ndarray,
    force: np.ndarray,
    force_rate: float,
    sample_rate: float,
    sample_count: int,
    block_state: np.ndarray,
    state_poles: np.ndarray,
    floor: float,
    loudness: np.ndarray | None = None,
) -> np.ndarray:
    """The velocity readouts of a bank driven by a piece's strikes.

    Args:
        bank: The modes.
        gain: Strike gain of each mode, shape (strikes, modes).
        onset: Onset times [s], shape (strikes,).
        force: Contact force [N] from each onset, shape (strikes, window).
        force_rate: Rate of the force samples [Hz].
        sample_rate: Audio rate [Hz].
        sample_count: Output length.
        block_state: State of each block, shape (ceil(sample_count / BLOCK),), int.
        state_poles: Poles of each state [1/s], shape (states, modes).
        floor: Amplitude [readout units] below which a mode is inaudible.
        loudness: Readout weight of each mode's amplitude in that test, shape (modes,) (default: its
            largest ``|readout|``; a bank of some of a piece's channels passes the piece's).

    Returns:
        Shape (channels, sample_count), float64: ``Σ_m readout[ch, m] · v_m``.
    """
    heard = onset < sample_count / sample_rate
    gain, onset, force = gain[heard], onset[heard], force[heard]
    order = np.argsort(-bank.decay_time, kind="stable")  # longest-lived first: live modes form a prefix
    bank = ModeBank(bank.frequency[order], bank.decay_time[order], bank.modal_mass[order], bank.readout[:, order])
    gain, state_poles = gain[:, order], state_poles[:, order]
    loudness = np.abs(bank.readout).max(axis=0) if loudness is None else loudness[order]
    channels = bank.readout.shape[0]
    block_count = int(block_state.shape[0])
    contact = int(np.ceil(force.shape[1] / force_rate * sample_rate))
    out = np.zeros((channels, (block_count + 1) * BLOCK + contact + 2), dtype=np.float64)
    injection: dict[int, np.ndarray] = {}
    tables = _Tables(bank, state_poles, sample_rate, BLOCK + contact + 2, int(np.ceil(sample_rate / force_rate)) + 1)
    for first in range(0, onset.shape[0], _STRIKE_CHUNK):
        chunk = slice(first, first + _STRIKE_CHUNK)
        _strike_chunk(bank, gain[chunk], onset[chunk], force[chunk], force_rate, sample_rate, block_state,
                      state_poles, floor, loudness, out, injection, tables)
    _free_decay(bank, injection, sample_rate, block_state, state_poles, floor, loudness, out, tables)
    return out[:, :sample_count]


def _strike_chunk(bank, gain, onset, force, force_rate, sample_rate, block_state, state_poles, floor, loudness, out,
                  injection, tables) -> None:
    """Add some strikes' free-decay amplitudes to ``injection`` (block → amplitudes at its start)
    and their direct samples (before the onset in their first block, and during the contact) to ``out``.

    With ``A = c · total · e^{s (start/fs − onset)}`` injected at the block start ``start``, the
    exact response differs from ``Re(readout · A e^{s(n − start)/fs})`` only up to the contact's
    end: by ``−Re(readout · A P[n − start])`` there, plus, during the contact (audio sample ``n`` in
    force sample ``k``, ``j = n − n_k``), ``Re(readout · c (D_k e^{s τ_k} e^{s j/fs} − F_k / s))``
    with ``τ_k = n_k/fs − onset``. Both are matrix products with per-state tables."""
    nonzero = np.flatnonzero(np.any(force != 0.0, axis=0))
    window = int(nonzero[-1]) + 1 if nonzero.size else 1
    force = force[:, :window].astype(np.float64)
    onset_block = np.minimum((onset * sample_rate).astype(np.int64) // BLOCK, block_state.shape[0] - 1)
    state = block_state[onset_block]
    pole = state_poles[state]
    coefficient = (1.0 + 1j * -pole.real / pole.imag) / bank.modal_mass * gain
    total, partial = contact_integrals(pole, force, force_rate)
    audible = np.abs(coefficient * total) * loudness >= floor
    coefficient = np.where(audible, coefficient, 0.0)
    start = onset_block * BLOCK
    amplitude = coefficient * total * np.exp(pole * (start / sample_rate - onset)[:, None])
    for s in range(onset.shape[0]):
        injection[int(onset_block[s])] = injection.get(int(onset_block[s]), 0.0) + amplitude[s]
    # n_k: the first audio sample in force sample k (k = window: the first after the contact)
    first = np.ceil((onset[:, None] + np.arange(window + 1)[None, :] / force_rate) * sample_rate).astype(np.int64)
    held = np.diff(first, axis=1)  # audio samples in each force sample, (strikes, window)
    lead = coefficient[:, None, :] * partial * np.exp(pole[:, None, :] * (first[:, :-1, None] / sample_rate
                                                                             - onset[:, None, None]))
    hold = -((bank.readout[None, :, :] * (coefficient / pole)[:, None, :]).sum(axis=2)).real  # (strikes, channels)
    channels = bank.readout.shape[0]
    for u in np.unique(state):
        table = tables.strike(int(u))
        same = np.flatnonzero(state == u)
        before = -(amplitude[same] @ table.direct).real.reshape(same.size, channels, -1)
        during = (lead[same].reshape(-1, bank.mode_count) @ table.held).real
        during = during.reshape(same.size, window, channels, -1).transpose(0, 2, 1, 3)
        for row, s in enumerate(same):
            length = int(first[s, -1] - start[s])
            out[:, start[s] : start[s] + length] += before[row, :, :length]
            runs = np.arange(during.shape[3])[None, :] < held[s][:, None]
            contact = during[row][:, runs] + hold[s][:, None] * np.repeat(force[s], held[s])[None, :]
            out[:, first[s, 0] : first[s, -1]] += contact


def _free_decay(bank, injection, sample_rate, block_state, state_poles, floor, loudness, out, tables) -> None:
    """Run the amplitudes through the blocks. Between events (an injection or a change of state) the
    amplitudes at block ``j`` of a segment are ``Z e^{s L j / fs}``; the segment's output is their
    product with the state's table in runs of at most :data:`_ROWS` blocks, each leaving out the modes
    that have fallen below ``floor`` by its start: a run lasts until half its modes have fallen silent
    or as long as the runs before it together (a strike's high modes die within a few blocks)."""
    block_count = block_state.shape[0]
    events = set(injection) | set((np.flatnonzero(np.diff(block_state)) + 1).tolist())
    boundaries = sorted(events | {block_count})
    amplitude = np.zeros(bank.mode_count, dtype=np.complex128)
    channels = bank.readout.shape[0]
    at = 0
    for b in boundaries:
        if b > at and np.any(amplitude):
            state = int(block_state[at])
            table = tables.free(state)
            real, imag, powers = table.real, table.imag, table.powers
            pole = state_poles[state]
            level = np.abs(amplitude) * loudness
            alive = np.ceil(np.log(np.maximum(level, floor) / floor) / (-pole.real * BLOCK / sample_rate))
            first, last = 0, min(b - at, int(alive.max(initial=0.0)) + 1)
            while first < last:
                running = alive >= first
                live = int(np.flatnonzero(running)[-1]) + 1  # modes run longest-lived first
                lives = alive[:live][running[:live]]
                half = int(np.partition(lives, lives.size // 2)[lives.size // 2]) - first  # until half fall silent
                rows = min(max(first, half, 1), _ROWS, b - at - first)
                start = amplitude[:live] * np.exp(pole[:live] * (first * BLOCK / sample_rate))
                start = start[None, :] * powers[:rows, :live]
                signal = start.real.astype(np.float32) @ real[:live] + start.imag.astype(np.float32) @ imag[:live]
                signal = signal.reshape(rows, channels, BLOCK).transpose(1, 0, 2).reshape(channels, -1)
                begin = (at + first) * BLOCK
                out[:, begin : begin + rows * BLOCK] += signal
                first += rows
            amplitude = amplitude * np.exp(pole * (b - at) * BLOCK / sample_rate)
            amplitude[np.abs(amplitude) * loudness < floor] = 0.0
        if b in injection:
            amplitude = amplitude + injection[b]
        at = b


class _Tables:
    """Each state's tables, built when first asked for: ``strike(state)`` for the strikes' direct
    samples, ``free(state)`` for the free decay (most states, a glide's steps, only run free).

    ``direct``: ``readout[ch, m] · e^{s_m k / fs}`` for ``k < span``, shape (modes, channels · span),
    complex; ``held``: the same for ``k < ceil(fs / fr) + 1``, shape (modes, channels · that);
    ``real``, ``imag``: ``Re`` and ``−Im`` of its first :data:`BLOCK` samples, float32, so that
    ``Re Z @ real + Im Z @ imag = Re(Z @ (readout · P))``; ``powers``: ``e^{s_m L j / fs}`` for
    ``j < _ROWS``, shape (_ROWS, modes).
    """

    def __init__(self, bank: ModeBank, state_poles: np.ndarray, sample_rate: float, span: int, held: int):
        self.bank, self.state_poles, self.sample_rate, self.span, self.held_span = bank, state_poles, sample_rate, span, held
        self._strike: dict[int, SimpleNamespace] = {}
        self._free: dict[int, SimpleNamespace] = {}

    def _weighted(self, state: int, count: int) -> np.ndarray:
        """``readout[ch, m] · e^{s_m k / fs}`` for ``k < count``, shape (modes, channels, count)."""
        grow = _powers(np.exp(self.state_poles[state] / self.sample_rate), count).T  # (modes, k)
        return self.bank.readout.T[:, :, None] * grow[:, None, :]

    def strike(self, state: int) -> SimpleNamespace:
        if state not in self._strike:
            weighted = self._weighted(state, max(self.span, self.held_span))
            modes = self.bank.mode_count
            self._strike[state] = SimpleNamespace(
                direct=np.ascontiguousarray(weighted[:, :, : self.span]).reshape(modes, -1),
                held=np.ascontiguousarray(weighted[:, :, : self.held_span]).reshape(modes, -1))
        return self._strike[state]

    def free(self, state: int) -> SimpleNamespace:
        if state not in self._free:
            block = self._weighted(state, BLOCK).reshape(self.bank.mode_count, -1)
            pole = self.state_poles[state]
            self._free[state] = SimpleNamespace(
                real=block.real.astype(np.float32), imag=(-block.imag).astype(np.float32),
                powers=_powers(np.exp(pole * BLOCK / self.sample_rate), _ROWS))
        return self._free[state]
