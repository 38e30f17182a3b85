"""The fused simulation step: one Warp thread per variant runs many steps with its state in registers.

Each step: sample the reference at the step's time, forward kinematics, the drum's contact force
on each stick tip (Hunt–Crossley, applied through the tip Jacobian's transpose; it also decides
whether the step is sub-stepped), targets (joint mode: the reference angles; hybrid mode: one DLS
IK step toward the reference tip), the mass matrix (CRBA) of the implicit system below and its
LDLᵀ factors, bias forces (RNEA; after the factorisation, whose chain of divisions the CPU overlaps
with them), PD springs, soft limits and the semi-implicit update that treats the springs and
dampers implicitly:

    (M + A + h·Kd + h²·Ks) Δq̇ = h·(Ks(θ_T − q − h q̇) − Kd q̇ − c(q, q̇) + τ_limit + Jᵀ f_c),
    q̇ ← q̇ + Δq̇,   q ← q + h q̇,

with ``A`` the armature and ``Kd`` the controller's plus the passive damping. A step whose tip is
in contact, or close enough to touch within the step, is split into ``contact_substeps`` sub-steps
(so a 3 ms contact is resolved with ≥ 10 samples at dt = 1 ms and 10 sub-steps); strike events are
tracked at every (sub-)step (:mod:`.events`). Frames are written to the recording at every
``record_every``-th step (the plates' tilt angles by the swinging kernel only). A variant whose
state turns non-finite is flagged, its last finite state kept, and it no longer advances.
"""


import functools

import warp as wp

from ..core.enums import Mode
from .articulation import Topology, articulation_funcs
from .cache import cached_kernel
from .contact import drum_force, drum_gap, drum_out_of_reach, piece_side
from .control import limit_torque, make_dls_step, pd_torque, reference_frame, reference_tip
from .events import StrikeEvent, StrikeTracker, track_strike
from .math import rotate_about_axis
from .modal import membrane_add_load, membrane_motion, membrane_step
from .plate import CHOKE_TIME, plate_axes, plate_step, plate_surface_velocity, plate_torque

__all__ = ["CPU_COMPILER_FLAGS", "HEAD_TRAVEL", "MAX_TIP_SPEED", "NEAR_CONTACT", "SPEED_LIMIT", "step_kernel"]

wp.set_module_options({"enable_backward": False})

SPEED_LIMIT = 1.0e4
"""Joint speed [rad/s] above which a variant counts as diverged."""
NEAR_CONTACT = 0.003
"""Gap [m] (beyond the distance the tip covers in two steps) under which a step is sub-stepped."""
MAX_TIP_SPEED = 30.0
"""Fastest tip [m/s] the contact check allows for: farther than two steps at this speed, the tip's
velocity is not even evaluated."""
HEAD_TRAVEL = 0.01
"""Largest displacement [m] of a vibrating head toward the stick that the coupled contact check
allows for."""

CPU_COMPILER_FLAGS = (wp.config.cpu_compiler_flags or "-march=native") + (
    " -ffp-contract=fast -mreassociate -fno-signed-zeros -freciprocal-math"
)
"""Warp's default CPU flags plus fused multiply-add contraction and the algebra of fast-math that keeps
infinities and NaNs (the divergence check needs ``isfinite``): reassociation, unsigned zeros and
reciprocals (together ≈ 25 % faster, docs/performance.md)."""


@functools.cache
def step_kernel(topology: Topology, mode: str, *, coupled: bool = False, pieces: int = 1,
                swing: bool = False) -> wp.Kernel:
    """The fused step kernel for ``topology`` in control ``mode`` (``"joint"`` or ``"hybrid"``), built once.

    ``pieces``: how many contact bodies (drums, plates, pedal stops; :mod:`warp_percussion.bodies.kit`)
    each variant has; every stick is checked against each, and strikes are tracked per stick and piece.

    ``swing``: the plates (pieces with a ``plate_inertia``) tilt on their stands (:mod:`.plate`): each
    (sub-)step measures the contact against the tilted plate moving at ``ω × r`` (penetration, the
    Hunt–Crossley rate, friction's slip and the strike's approach speed are relative to it), and
    steps the tilts ``tilt_io`` with the moments of the sticks' forces. Without it they are not read.

    ``coupled``: two-way coupling with the drum head's membrane modes (:mod:`.modal`). Every
    (sub-)step reads the head's displacement and velocity under each tip (the contact is measured
    against the moving head) and advances the head's modes with the tips' normal forces, with the
    exact step coefficients for ``dt`` (``head_transition[0]``) or the contact sub-step
    (``head_transition[1]``). Without it the membrane arguments are not read.
    """
    if mode not in Mode.values():
        raise ValueError(f"unknown control mode {mode!r}; expected one of {Mode.values()}")
    if coupled and pieces != 1:
        raise ValueError("two-way membrane coupling is for a single drum (pieces=1)")
    funcs = articulation_funcs(topology)
    n = topology.dof_count
    hands = topology.hand_count
    stick_bodies = topology.stick_bodies
    hybrid = mode == "hybrid"
    # joints that follow the reference angles even in hybrid mode (actuated, not in any hand chain)
    in_hand_chain = tuple(any(topology.hand_dofs(h)[i] for h in range(hands)) for i in range(n))
    track_angle = tuple(topology.actuated[i] and not (hybrid and in_hand_chain[i]) for i in range(n))
    dls_steps = tuple(make_dls_step(topology, funcs, h) for h in range(hands))
    passive_grip = tuple(not topology.actuated[b] for b in stick_bodies)
    vec_n = funcs.vec_n
    mat_h3 = wp.types.matrix(shape=(hands, 3), dtype=float)
    mat_h2 = wp.types.matrix(shape=(hands, 2), dtype=float)
    mat_hp = wp.types.matrix(shape=(hands, pieces), dtype=float)
    mat_hp_int = wp.types.matrix(shape=(hands, pieces), dtype=int)
    mat_p4 = wp.types.matrix(shape=(pieces, 4), dtype=float)
    mat_p2 = wp.types.matrix(shape=(pieces, 2), dtype=float)
    mat_hp3 = wp.types.matrix(shape=(hands * pieces, 3), dtype=float)  # a vec3 per (hand, piece): row hand·pieces + p
    head_travel = HEAD_TRAVEL if coupled else 0.0
    fk = funcs.forward_kinematics
    stick_point = funcs.stick_point
    stick_jacobians = funcs.stick_jacobian

    @cached_kernel((topology, mode, coupled, pieces, swing), cpu_compiler_flags=CPU_COMPILER_FLAGS)
    def _step_variants(
        # Model:
        gravity: wp.vec3,
        root_position: wp.array[wp.vec3],
        joint_offset: wp.array2d[wp.vec3],
        joint_frame: wp.array2d[wp.mat33],
        body_mass: wp.array2d[float],
        body_com: wp.array2d[wp.vec3],
        body_inertia: wp.array2d[wp.mat33],
        joint_armature: wp.array2d[float],
        joint_damping: wp.array2d[float],
        joint_lower: wp.array2d[float],
        joint_upper: wp.array2d[float],
        joint_limit_stiffness: wp.array2d[float],
        joint_rest: wp.array2d[float],
        joint_ks: wp.array2d[float],
        joint_kd: wp.array2d[float],
        stick_tip: wp.array2d[wp.vec3],
        stick_butt: wp.array2d[wp.vec3],
        tip_radius: wp.array2d[float],
        drum_center: wp.array2d[wp.vec3],
        drum_frame: wp.array2d[wp.mat33],
        drum_radius: wp.array2d[float],
        rim_radius: wp.array2d[float],
        rim_height: wp.array2d[float],
        head_stiffness: wp.array3d[float],
        head_damping: wp.array2d[float],
        rim_stiffness: wp.array3d[float],
        rim_damping: wp.array2d[float],
        friction: wp.array2d[float],
        friction_velocity: wp.array2d[float],
        two_sided: wp.array2d[int],
        plate_inertia: wp.array2d[float],
        plate_stiffness: wp.array2d[float],
        plate_damping: wp.array2d[float],
        plate_hold: wp.array2d[wp.vec2],
        ik_gain: wp.array[float],
        ik_damping: wp.array[float],
        ik_nullspace_gain: wp.array[float],
        ik_nullspace_reference: wp.array[float],
        gravity_compensation: wp.array[float],
        # Reference:
        ref_rate: wp.array[float],
        ref_frame_count: wp.array[int],
        ref_index: wp.array[int],
        ref_q: wp.array3d[float],
        ref_tip: wp.array3d[wp.vec3],
        # Schedule:
        dt: float,
        variant_offset: int,
        step_begin: int,
        step_end: int,
        step_total: int,
        record_every: int,
        record_frame_offset: int,
        contact_substeps: int,
        merge_gap: float,
        # State in/out:
        q_io: wp.array2d[float],
        qd_io: wp.array2d[float],
        diverged_io: wp.array[int],
        tilt_io: wp.array2d[wp.vec4],
        # Strikes in/out:
        tracker_io: wp.array2d[StrikeTracker],
        event_io: wp.array2d[StrikeEvent],
        event_count_io: wp.array[int],
        event_overflow_io: wp.array[int],
        force_window_io: wp.array3d[float],
        # Membrane (two-way coupling; read only by the coupled kernel):
        head_transition: wp.array3d[wp.vec4],
        head_input: wp.array3d[wp.vec2],
        head_order: wp.array2d[int],
        head_wavenumber: wp.array2d[float],
        head_state_io: wp.array2d[wp.vec4],
        # Recording out:
        q_out: wp.array3d[float],
        qd_out: wp.array3d[float],
        tau_out: wp.array3d[float],
        q_ref_out: wp.array3d[float],
        tip_out: wp.array3d[wp.vec3],
        tip_ref_out: wp.array3d[wp.vec3],
        butt_out: wp.array3d[wp.vec3],
        contact_force_out: wp.array3d[wp.vec3],
        body_pos_out: wp.array3d[wp.vec3],
        body_rot_out: wp.array3d[wp.quat],
        tilt_out: wp.array3d[wp.vec2],
    ):
        v = wp.tid() + variant_offset
        r = ref_index[v]
        frame_count = ref_frame_count[r]
        rate = ref_rate[r]
        q = vec_n()
        qd = vec_n()
        q_rest = vec_n()
        for i in range(wp.static(n)):
            q[i] = q_io[v, i]
            qd[i] = qd_io[v, i]
            q_rest[i] = joint_rest[v, i]
        diverged = diverged_io[v]
        plates = mat_p4()  # each plate's tilt (angles, rates)
        if wp.static(swing):
            for p in range(wp.static(pieces)):
                plates[p] = tilt_io[v, p]
        last = step_end
        if step_end == step_total:
            last = step_end + 1  # one more pass to record the final state
        force_rate = float(contact_substeps) / dt
        reach = 2.0 * dt * MAX_TIP_SPEED + NEAR_CONTACT + wp.static(head_travel)  # a tip farther is not checked
        for step in range(step_begin, last):
            sub_count = int(1)
            sub_dt = float(dt)
            sub = int(0)
            while sub < sub_count:
                time = float(step) * dt + float(sub) * sub_dt
                i0, blend = reference_frame(time, rate, frame_count)
                q_ref = vec_n()
                for i in range(wp.static(n)):
                    q_ref[i] = (1.0 - blend) * ref_q[r, i0, i] + blend * ref_q[r, i0 + 1, i]
                rot_rows, pos, axis = fk(root_position[v], joint_offset, joint_frame, v, q)
                # contact first: whether this step is sub-stepped sets the implicit springs' step
                tips = mat_h3()
                forces = mat_h3()
                rim_forces = mat_h3()
                approach = mat_hp()  # each tip's speed toward each piece's surface, relative to it
                plate_torques = mat_p2()
                tau_contact = vec_n()
                close = mat_hp_int()  # 1 where the tip might reach the piece within two steps
                normal_forces = mat_hp()  # each piece's force on each tip along its normal
                rim_touched = mat_hp_int()
                depths = mat_hp()  # each tip's penetration of each piece (> 0 in contact)
                locals_ = mat_hp3()  # each tip centre in each close piece's coordinates (its side's)
                normals = mat_hp3()  # each close piece's normal (its side's) [-]
                contact_polar = mat_h2()  # (r, θ) on the head under each tip (coupled)
                near = int(0)
                for hand in range(wp.static(hands)):
                    tip = stick_point(rot_rows, pos, wp.static(stick_bodies[hand]), stick_tip[v, hand])
                    tips[hand] = tip
                    tip_r = tip_radius[v, hand]
                    for p in range(wp.static(pieces)):
                        # only a tip that could reach the piece within two steps needs its velocity
                        # (Jacobian), the piece's force and the torques Jᵀ f
                        axes = drum_frame[v, p]
                        if wp.static(swing):
                            axes = plate_axes(axes, plates[p], plate_inertia[v, p])
                        frame, local = piece_side(axes, drum_center[v, p], tip, two_sided[v, p])
                        radius = drum_radius[v, p]
                        if not drum_out_of_reach(local, tip_r, radius, rim_radius[v, p], rim_height[v, p], reach):
                            gap = drum_gap(local, tip_r, radius, rim_radius[v, p], rim_height[v, p])
                            if gap < reach:
                                close[hand, p] = 1
                                jac_t = wp.static(stick_jacobians[hand])(pos, axis, tip)
                                tip_velocity = wp.vec3(0.0)
                                for i in range(wp.static(n)):
                                    tip_velocity = tip_velocity + jac_t[i] * qd[i]
                                normal = wp.vec3(frame[2, 0], frame[2, 1], frame[2, 2])
                                locals_[wp.static(hand * pieces + p)] = local
                                normals[wp.static(hand * pieces + p)] = normal
                                if wp.static(swing):
                                    arm = tip - tip_r * normal - drum_center[v, p]  # from the plate's centre
                                    tip_velocity = tip_velocity - plate_surface_velocity(drum_frame[v, p], plates[p],
                                                                                         arm)
                                approach[hand, p] = -wp.dot(tip_velocity, normal)
                                head_motion = wp.vec2(0.0)
                                if wp.static(coupled):
                                    rho = wp.sqrt(local[0] * local[0] + local[1] * local[1])
                                    if rho < radius:
                                        theta = wp.atan2(local[1], local[0])
                                        contact_polar[hand] = wp.vec2(rho, theta)
                                        head_motion = membrane_motion(head_state_io, head_order, head_wavenumber, v,
                                                                      rho, theta)
                                    gap = gap - wp.max(head_motion[0], 0.0)
                                if gap < 2.0 * dt * wp.length(tip_velocity) + NEAR_CONTACT:
                                    near = 1
                                if gap < 0.0:
                                    depths[hand, p] = -gap
                                    f_head, f_rim = drum_force(
                                        local, tip_velocity, tip_r, frame, radius, rim_radius[v, p],
                                        rim_height[v, p], head_stiffness[v, hand, p], head_damping[v, p],
                                        rim_stiffness[v, hand, p], rim_damping[v, p], friction[v, p],
                                        friction_velocity[v, p], head_motion[0], head_motion[1],
                                    )
                                    f = f_head + f_rim
                                    forces[hand] = forces[hand] + f
                                    rim_forces[hand] = rim_forces[hand] + f_rim
                                    normal_forces[hand, p] = wp.dot(f, normal)
                                    if wp.static(swing):
                                        plate_torques[p] = plate_torques[p] + plate_torque(drum_frame[v, p], arm, -f)
                                    if wp.length_sq(f_rim) > 0.0:
                                        rim_touched[hand, p] = 1
                                    for i in range(wp.static(n)):
                                        tau_contact[i] = tau_contact[i] + wp.dot(jac_t[i], f)
                if sub == 0 and near == 1:
                    sub_count = contact_substeps
                    sub_dt = dt / float(contact_substeps)
                # targets θ_T
                target = vec_n()
                for i in range(wp.static(n)):
                    if wp.static(track_angle[i]):
                        target[i] = q_ref[i]
                    else:
                        target[i] = q_rest[i]
                tip_refs = mat_h3()
                posture = q_rest + ik_nullspace_reference[v] * (q_ref - q_rest)
                for hand in range(wp.static(hands)):
                    if wp.static(hybrid):  # joint mode needs the reference tip only where it records
                        tip_refs[hand] = reference_tip(ref_tip, r, i0, blend, hand)
                        held_tip = tips[hand]
                        if wp.static(passive_grip[hand]):
                            # steer the stick as held: its passive grip joint at rest (docs/physics.md §4: the
                            # fulcrum's own fast swing is the stick's, not something the arm chases)
                            b = wp.static(stick_bodies[hand])
                            held = rotate_about_axis(
                                funcs.body_rotation(rot_rows, b),
                                wp.static(topology.axes[stick_bodies[hand]][0]),
                                wp.static(float(topology.axes[stick_bodies[hand]][1])),
                                q_rest[b] - q[b],
                            )
                            held_tip = pos[b] + held * stick_tip[v, hand]
                        delta = wp.static(dls_steps[hand])(
                            pos, axis, held_tip, tip_refs[hand], q, posture, ik_gain[v], ik_damping[v],
                            ik_nullspace_gain[v],
                        )
                        for i in range(wp.static(n)):
                            if wp.static(topology.hand_dofs(hand)[i]):
                                target[i] = q[i] + delta[i]
                # the factorisation of M + A + h·Kd + h²·Ks is a chain of divisions: the bias forces
                # after it are independent work for the CPU meanwhile
                rel = funcs.relative_positions(pos, root_position[v])
                moment = funcs.joint_moments(rel, axis)
                mass, first_moment, inertia_rows = funcs.body_inertias(
                    body_mass, body_com, body_inertia, v, rot_rows, rel
                )
                mass_c, first_moment_c, inertia_rows_c = funcs.composite_inertias(mass, first_moment, inertia_rows)
                m = funcs.mass_matrix(mass_c, first_moment_c, inertia_rows_c, axis, moment)
                for i in range(wp.static(n)):
                    m[i, i] = (m[i, i] + joint_armature[v, i] + sub_dt * (joint_kd[v, i] + joint_damping[v, i])
                               + sub_dt * sub_dt * joint_ks[v, i])
                low, inv_diag = funcs.factor_spd(m)
                bias = funcs.bias_forces(gravity, mass, first_moment, inertia_rows, qd, axis, moment)
                feedforward = gravity_compensation[v] * funcs.gravity_torques(
                    gravity, mass_c, first_moment_c, rel, axis
                )
                if sub == 0 and step % record_every == 0:
                    fr = step // record_every - record_frame_offset
                    for i in range(wp.static(n)):
                        q_out[v, fr, i] = q[i]
                        qd_out[v, fr, i] = qd[i]
                        tau_out[v, fr, i] = feedforward[i] + pd_torque(
                            joint_ks[v, i], joint_kd[v, i], target[i], q[i], qd[i]
                        )
                        q_ref_out[v, fr, i] = q_ref[i]
                        body_pos_out[v, fr, i] = pos[i]
                        body_rot_out[v, fr, i] = wp.quat_from_matrix(funcs.body_rotation(rot_rows, i))
                    for hand in range(wp.static(hands)):
                        tip_out[v, fr, hand] = tips[hand]
                        if wp.static(hybrid):
                            tip_ref_out[v, fr, hand] = tip_refs[hand]
                        else:
                            tip_ref_out[v, fr, hand] = reference_tip(ref_tip, r, i0, blend, hand)
                        butt_out[v, fr, hand] = stick_point(
                            rot_rows, pos, wp.static(stick_bodies[hand]), stick_butt[v, hand]
                        )
                        contact_force_out[v, fr, hand] = forces[hand]
                    if wp.static(swing):
                        for p in range(wp.static(pieces)):
                            tilt_out[v, fr, p] = wp.vec2(plates[p][0], plates[p][1])
                if step < step_total and diverged == 0:
                    rhs = vec_n()
                    for i in range(wp.static(n)):
                        ks = joint_ks[v, i]
                        kd = joint_kd[v, i] + joint_damping[v, i]
                        tau = feedforward[i] + pd_torque(ks, kd, target[i] - sub_dt * qd[i], q[i], qd[i])
                        tau = tau + limit_torque(
                            joint_limit_stiffness[v, i], joint_lower[v, i], joint_upper[v, i], q[i]
                        )
                        rhs[i] = sub_dt * (tau + tau_contact[i] - bias[i])
                    dqd = funcs.solve_factored(low, inv_diag, rhs)
                    qd_new = qd + dqd
                    q_new = q + sub_dt * qd_new
                    total = float(0.0)  # a NaN or infinity anywhere makes the sum non-finite
                    fastest = float(0.0)
                    for i in range(wp.static(n)):
                        total = total + q_new[i]
                        fastest = wp.max(fastest, wp.abs(qd_new[i]))
                    if wp.isfinite(total) and fastest < SPEED_LIMIT:
                        q = q_new
                        qd = qd_new
                    else:
                        diverged = 1
                    if wp.static(coupled):
                        # the head's modes over this (sub-)step, pressed by each stick's head force
                        size = int(0)
                        if sub_count > 1:
                            size = 1
                        head_frame = drum_frame[v, 0]
                        head_normal = wp.vec3(head_frame[2, 0], head_frame[2, 1], head_frame[2, 2])
                        for hand in range(wp.static(hands)):
                            press = wp.dot(forces[hand] - rim_forces[hand], head_normal)
                            polar = contact_polar[hand]
                            if wp.static(hand == 0):
                                membrane_step(head_transition[size], head_input[size], head_order, head_wavenumber,
                                              head_state_io, v, press, polar[0], polar[1])
                            else:
                                membrane_add_load(head_input[size], head_order, head_wavenumber, head_state_io, v,
                                                  press, polar[0], polar[1])
                    for hand in range(wp.static(hands)):
                        for p in range(wp.static(pieces)):
                            if close[hand, p] == 1:  # the contact pass's tip, side and coordinates
                                track_strike(
                                    event_io, event_count_io, event_overflow_io, tracker_io, force_window_io, v,
                                    hand, p, pieces, time, sub_dt, force_rate, merge_gap,
                                    normal_forces[hand, p], rim_touched[hand, p], locals_[wp.static(hand * pieces + p)],
                                    tips[hand] - tip_radius[v, hand] * normals[wp.static(hand * pieces + p)],
                                    approach[hand, p],
                                    depths[hand, p],
                                )
                    if wp.static(swing):
                        # the plates after this (sub-)step, turned by the moments of the sticks' forces
                        for p in range(wp.static(pieces)):
                            if plate_inertia[v, p] > 0.0:
                                damping = plate_damping[v, p]
                                hold = plate_hold[v, p]
                                if time >= hold[0] and time < hold[1]:
                                    damping = damping + plate_inertia[v, p] / CHOKE_TIME
                                plates[p] = plate_step(plates[p], plate_torques[p], plate_inertia[v, p],
                                                       plate_stiffness[v, p], damping, sub_dt)
                sub += 1
        for i in range(wp.static(n)):
            q_io[v, i] = q[i]
            qd_io[v, i] = qd[i]
        diverged_io[v] = diverged
        if wp.static(swing):
            for p in range(wp.static(pieces)):
                tilt_io[v, p] = plates[p]

    return _step_variants
