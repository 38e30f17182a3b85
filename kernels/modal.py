"""Modal drum head: exact discrete-time membrane modes driven by strike forces.

A circular membrane of radius ``R`` vibrates as a sum of modes ``k = (m, n)`` with shape
``J_m(κ_k r) cos m(θ − θ₀)``, where ``κ_k = j_mn / R`` is the radial wavenumber [1/m]. Each mode
coordinate ``x_k`` [m] (the head's displacement along +z, world up, where the shape is 1) obeys

    x'' + 2 σ_k x' + ω_k² x = Q_k(t) / M_k,

with decay rate ``σ_k = 1/τ_k`` [1/s], modal mass ``M_k`` [kg] and generalised force
``Q_k = −F · J_m(κ_k r_c) cos m(θ_c − θ₀)`` for a normal force ``F`` [N] that presses the head
(along −z) at the polar point ``(r_c, θ_c)``.

Both the audio synthesis and the two-way (coupled) head step use the exact zero-order-hold
discretisation of that oscillator over a step ``h``: the force is held constant over each step and

    (x, v)[i + 1] = A · (x, v)[i] + B · Q[i],

with ``A = exp(h · [[0, 1], [−ω², −2σ]])`` stored row-major as ``(a00, a01, a10, a11)`` and
``B = (∫₀ʰ e^{At} dt) · (0, 1/M)`` stored as ``(b0, b1)`` [m/N, m/(N·s)]. The poles of ``A`` are
exactly ``exp((−σ ± iω_d) h)``, so mode frequencies and decay times carry no discretisation error
at any rate. The host computes ``A`` and ``B`` in double precision
(:func:`warp_percussion.bodies.membrane.step_coefficients`).

Padded modes (where variants have fewer modes than the table width) have ``A = B = 0`` and a zero
readout weight; they stay at rest and contribute nothing.

Two-way state layout (the simulator steps it alongside the contact), per variant and mode:
``state: wp.array2d[wp.vec4]``, shape (variant_count, mode_count), components
``(x_cos [m], v_cos [m/s], x_sin [m], v_sin [m/s])`` for the partners ``cos mθ`` and ``sin mθ``
in the drum's fixed frame (θ measured from the world +x axis around +z). For ``m = 0`` the sine
partner has zero shape everywhere, is never excited and stays 0.
"""

from typing import Any

import warp as wp

__all__ = [
    "MODE_LANES",
    "bessel_j",
    "evaluate_displacement",
    "evaluate_strike_gains",
    "membrane_add_load",
    "membrane_motion",
    "membrane_step",
    "step_membrane",
    "synthesize_mode_lanes",
]

wp.set_module_options({"enable_backward": False})

_RESCALE_ABOVE = wp.constant(wp.float64(1.0e100))
"""Miller recurrence values above this are rescaled to stay far from float64 overflow."""


@wp.func
def bessel_j(order: int, x: wp.float64) -> wp.float64:
    """Bessel function of the first kind ``J_order(x)`` for ``order ≥ 0`` and ``x ≥ 0``.

    Miller's backward recurrence ``J_{k−1} = (2k/x) J_k − J_{k+1}`` started well above
    ``max(order, x)`` and normalised with ``J_0 + 2 Σ_{k≥1} J_{2k} = 1``; accurate to ~1e-13 for
    the arguments a drum head needs (``x`` up to a few tens).
    """
    zero = wp.float64(0.0)
    if x <= zero:
        if order == 0:
            return wp.float64(1.0)
        return zero
    span = wp.max(order, int(x) + 1)
    top = span + 20 + int(wp.sqrt(wp.float64(160 * span)))
    top = top + top % 2
    two_over_x = wp.float64(2.0) / x
    j_above = zero
    j_here = wp.float64(1.0)
    norm = wp.float64(2.0)
    result = zero
    k = top
    while k > 0:
        j_below = wp.float64(k) * two_over_x * j_here - j_above
        j_above = j_here
        j_here = j_below
        k -= 1
        if k == order:
            result = j_here
        if k > 0 and k % 2 == 0:
            norm += wp.float64(2.0) * j_here
        if wp.abs(j_here) > _RESCALE_ABOVE:
            scale = wp.float64(1.0) / _RESCALE_ABOVE
            j_here *= scale
            j_above *= scale
            result *= scale
            norm *= scale
    norm += j_here
    return result / norm


@wp.func
def _held_force_average(
    force_window: wp.array2d[float],
    strike: int,
    start: wp.float64,
    end: wp.float64,
    force_rate: wp.float64,
) -> wp.float64:
    """Mean over ``[start, end)`` (s after the onset) of a strike's sample-and-hold force [N].

    Force sample ``i`` acts on ``[i, i + 1) / force_rate``; before the onset and after the window
    the force is zero.
    """
    zero = wp.float64(0.0)
    window = force_window.shape[1]
    first = wp.max(int(wp.floor(start * force_rate)), 0)
    last = wp.min(int(wp.floor(end * force_rate)), window - 1)
    total = zero
    for i in range(first, last + 1):
        lo = wp.max(start, wp.float64(i) / force_rate)
        hi = wp.min(end, wp.float64(i + 1) / force_rate)
        if hi > lo:
            total += wp.float64(force_window[strike, i]) * (hi - lo)
    return total / (end - start)


@wp.kernel
def evaluate_strike_gains(
    # Model:
    mode_order: wp.array2d[int],
    mode_wavenumber: wp.array2d[wp.float64],
    listener_azimuth: wp.float64,
    # In:
    strike_variant_in: wp.array[int],
    strike_r_in: wp.array[wp.float64],
    strike_theta_in: wp.array[wp.float64],
    # Out:
    strike_gain_out: wp.array2d[wp.float64],
):
    strike, mode = wp.tid()
    variant = strike_variant_in[strike]
    order = mode_order[variant, mode]
    radial = bessel_j(order, mode_wavenumber[variant, mode] * strike_r_in[strike])
    angular = wp.cos(wp.float64(order) * (strike_theta_in[strike] - listener_azimuth))
    strike_gain_out[strike, mode] = -radial * angular


MODE_LANES = 5
"""Modes advanced together by one synthesis thread. One mode's recursion is latency-bound (≈ 3 ns per
sample on a CPU core); five independent ones overlap in the pipeline (≈ 1.3 ns per mode-sample) and
the presets' ten modes fill two groups. The mode axis of the synthesis arrays must be a multiple of
this (pad with silent modes)."""

_lanes = wp.types.vector(length=MODE_LANES, dtype=wp.float64)


@wp.func
def _gather_lanes(values: wp.array2d[wp.float64], row: int, first: int) -> _lanes:
    lanes = _lanes()
    for i in range(wp.static(MODE_LANES)):
        lanes[i] = values[row, first + i]
    return lanes


@wp.func
def _gather_component(values: wp.array2d[Any], row: int, first: int, component: int) -> _lanes:
    lanes = _lanes()
    for i in range(wp.static(MODE_LANES)):
        lanes[i] = values[row, first + i][component]
    return lanes


@wp.kernel
def synthesize_mode_lanes(
    # Model:
    mode_transition: wp.array2d[wp.vec4d],
    mode_input: wp.array2d[wp.vec2d],
    mode_readout: wp.array2d[wp.float64],
    sample_period: wp.float64,
    # In:
    variant_strike_start_in: wp.array[int],
    strike_sample_in: wp.array[int],
    strike_offset_in: wp.array[wp.float64],
    strike_gain_in: wp.array2d[wp.float64],
    force_window_in: wp.array2d[float],
    force_rate: wp.float64,
    strike_sample_span: int,
    # Out:
    signal_out: wp.array2d[float],
):
    group, variant = wp.tid()
    first_mode = group * wp.static(MODE_LANES)
    readout = _gather_lanes(mode_readout, variant, first_mode)
    if wp.length_sq(readout) == wp.float64(0.0):
        return
    a00 = _gather_component(mode_transition, variant, first_mode, 0)
    a01 = _gather_component(mode_transition, variant, first_mode, 1)
    a10 = _gather_component(mode_transition, variant, first_mode, 2)
    a11 = _gather_component(mode_transition, variant, first_mode, 3)
    b0 = _gather_component(mode_input, variant, first_mode, 0)
    b1 = _gather_component(mode_input, variant, first_mode, 1)
    end = variant_strike_start_in[variant + 1]
    active_first = variant_strike_start_in[variant]
    active_end = active_first
    x = _lanes()
    v = _lanes()
    for n in range(signal_out.shape[1]):
        wp.atomic_add(signal_out, variant, n, float(wp.dot(readout, v)))
        while active_end < end and strike_sample_in[active_end] <= n:
            active_end += 1
        while active_first < active_end and strike_sample_in[active_first] + strike_sample_span <= n:
            active_first += 1
        load = _lanes()
        for s in range(active_first, active_end):
            start = wp.float64(n - strike_sample_in[s]) * sample_period - strike_offset_in[s]
            force = _held_force_average(force_window_in, s, start, start + sample_period, force_rate)
            load += force * _gather_lanes(strike_gain_in, s, first_mode)
        x_next = wp.cw_mul(a00, x) + wp.cw_mul(a01, v) + wp.cw_mul(b0, load)
        v = wp.cw_mul(a10, x) + wp.cw_mul(a11, v) + wp.cw_mul(b1, load)
        x = x_next


@wp.func
def membrane_motion(
    state: wp.array2d[wp.vec4],
    mode_order: wp.array2d[int],
    mode_wavenumber: wp.array2d[float],
    variant: int,
    r: float,
    theta: float,
) -> wp.vec2:
    """Displacement [m] and velocity [m/s] of the head along +z at the polar point ``(r, θ)``.

    ``w = Σ_k J_m(κ_k r) (x_cos,k cos mθ + x_sin,k sin mθ)`` and ``ẇ`` likewise from the modal
    velocities, for ``r`` within [0, R] and ``θ`` [rad] from the head's u axis (world +x for a
    flat drum); ``w`` is negative where the head is pushed in. Returns ``(w, ẇ)``.
    """
    w = float(0.0)
    w_dot = float(0.0)
    for k in range(state.shape[1]):
        order = mode_order[variant, k]
        radial = float(bessel_j(order, wp.float64(mode_wavenumber[variant, k] * r)))
        q = state[variant, k]
        angle = float(order) * theta
        cos_part = radial * wp.cos(angle)
        sin_part = radial * wp.sin(angle)
        w += cos_part * q[0] + sin_part * q[2]
        w_dot += cos_part * q[1] + sin_part * q[3]
    return wp.vec2(w, w_dot)


@wp.func
def _point_load(order: int, wavenumber: float, force: float, r: float, theta: float) -> wp.vec2:
    """Generalised forces on a mode's ``cos mθ`` and ``sin mθ`` partners of a normal force [N]
    pressing the head (along −z) at ``(r, θ)``: ``−F J_m(κ r) (cos mθ, sin mθ)``."""
    if force == 0.0:
        return wp.vec2(0.0)
    radial = float(bessel_j(order, wp.float64(wavenumber * r)))
    angle = float(order) * theta
    return wp.vec2(-force * radial * wp.cos(angle), -force * radial * wp.sin(angle))


@wp.func
def membrane_step(
    mode_transition: wp.array2d[wp.vec4],
    mode_input: wp.array2d[wp.vec2],
    mode_order: wp.array2d[int],
    mode_wavenumber: wp.array2d[float],
    state: wp.array2d[wp.vec4],
    variant: int,
    force: float,
    r: float,
    theta: float,
):
    """Advance one variant's head state by one simulation step, in place.

    ``force`` [N] is the normal force pressing the head (along −z, ≥ 0 in contact) at ``(r, θ)``,
    held over the step; ``mode_transition``/``mode_input`` are ``A``/``B`` at the simulation step.
    Call it once per step from the simulator's own per-variant thread, after the contact force
    of the step is known.
    """
    for k in range(state.shape[1]):
        load = _point_load(mode_order[variant, k], mode_wavenumber[variant, k], force, r, theta)
        a = mode_transition[variant, k]
        b = mode_input[variant, k]
        q = state[variant, k]
        state[variant, k] = wp.vec4(
            a[0] * q[0] + a[1] * q[1] + b[0] * load[0],
            a[2] * q[0] + a[3] * q[1] + b[1] * load[0],
            a[0] * q[2] + a[1] * q[3] + b[0] * load[1],
            a[2] * q[2] + a[3] * q[3] + b[1] * load[1],
        )


@wp.func
def membrane_add_load(
    mode_input: wp.array2d[wp.vec2],
    mode_order: wp.array2d[int],
    mode_wavenumber: wp.array2d[float],
    state: wp.array2d[wp.vec4],
    variant: int,
    force: float,
    r: float,
    theta: float,
):
    """Add a second point force's response over the step just taken by :func:`membrane_step`.

    The step is linear, ``x ← A x + B (Q₁ + Q₂)``: after ``membrane_step`` with the first stick's
    force, this adds ``B Q₂`` for another stick pressing the same head at ``(r, θ)`` [m, rad].
    """
    if force != 0.0:
        for k in range(state.shape[1]):
            load = _point_load(mode_order[variant, k], mode_wavenumber[variant, k], force, r, theta)
            b = mode_input[variant, k]
            state[variant, k] = state[variant, k] + wp.vec4(b[0] * load[0], b[1] * load[0], b[0] * load[1], b[1] * load[1])


@wp.kernel
def step_membrane(
    # Model:
    mode_transition: wp.array2d[wp.vec4],
    mode_input: wp.array2d[wp.vec2],
    mode_order: wp.array2d[int],
    mode_wavenumber: wp.array2d[float],
    # In:
    contact_force_in: wp.array[float],
    contact_r_in: wp.array[float],
    contact_theta_in: wp.array[float],
    # Out:
    state_out: wp.array2d[wp.vec4],
):
    """:func:`membrane_step` in a launch of its own, one thread per variant (launched by
    :meth:`warp_percussion.bodies.membrane.MembraneModel.step`); per-variant inputs have shape (variant_count,)."""
    variant = wp.tid()
    membrane_step(
        mode_transition,
        mode_input,
        mode_order,
        mode_wavenumber,
        state_out,
        variant,
        contact_force_in[variant],
        contact_r_in[variant],
        contact_theta_in[variant],
    )


@wp.kernel
def evaluate_displacement(
    # Model:
    mode_order: wp.array2d[int],
    mode_wavenumber: wp.array2d[float],
    # In:
    state_in: wp.array2d[wp.vec4],
    point_r_in: wp.array[float],
    point_theta_in: wp.array[float],
    # Out:
    displacement_out: wp.array[float],
):
    """Head displacement along +z [m] at one polar point per variant (:func:`membrane_motion`), one
    thread per variant (launched by :meth:`warp_percussion.bodies.membrane.MembraneModel.displacement`)."""
    variant = wp.tid()
    displacement_out[variant] = membrane_motion(
        state_in, mode_order, mode_wavenumber, variant, point_r_in[variant], point_theta_in[variant]
    )[0]
