"""Batched queries behind the public API: forward kinematics with stick Jacobians, and forward dynamics."""


import functools

import warp as wp

from .articulation import Topology, articulation_funcs
from .cache import cached_kernel

__all__ = ["query_kernels"]

wp.set_module_options({"enable_backward": False})


@functools.cache
def query_kernels(topology: Topology) -> tuple[wp.Kernel, wp.Kernel]:
    """``(kinematics, dynamics)`` kernels for ``topology``, built once."""
    funcs = articulation_funcs(topology)
    n = topology.dof_count
    hands = topology.hand_count
    stick_bodies = topology.stick_bodies
    vec_n = funcs.vec_n

    @cached_kernel((topology,))
    def _forward_kinematics(
        # Model:
        root_position: wp.array[wp.vec3],
        joint_offset: wp.array2d[wp.vec3],
        joint_frame: wp.array2d[wp.mat33],
        stick_tip: wp.array2d[wp.vec3],
        stick_butt: wp.array2d[wp.vec3],
        # State in:
        q_in: wp.array2d[float],
        # out:
        body_pos_out: wp.array2d[wp.vec3],
        body_rot_out: wp.array2d[wp.mat33],
        joint_axis_out: wp.array2d[wp.vec3],
        tip_out: wp.array2d[wp.vec3],
        butt_out: wp.array2d[wp.vec3],
        tip_jacobian_out: wp.array3d[wp.vec3],
    ):
        v = wp.tid()
        q = vec_n()
        for i in range(wp.static(n)):
            q[i] = q_in[v, i]
        rot_rows, pos, axis = funcs.forward_kinematics(root_position[v], joint_offset, joint_frame, v, q)
        for i in range(wp.static(n)):
            body_pos_out[v, i] = pos[i]
            body_rot_out[v, i] = funcs.body_rotation(rot_rows, i)
            joint_axis_out[v, i] = axis[i]
        for h in range(wp.static(hands)):
            tip = funcs.stick_point(rot_rows, pos, wp.static(stick_bodies[h]), stick_tip[v, h])
            tip_out[v, h] = tip
            butt_out[v, h] = funcs.stick_point(rot_rows, pos, wp.static(stick_bodies[h]), stick_butt[v, h])
            jac_t = wp.static(funcs.stick_jacobian[h])(pos, axis, tip)
            for i in range(wp.static(n)):
                tip_jacobian_out[v, h, i] = jac_t[i]

    @cached_kernel((topology,))
    def _forward_dynamics(
        # Model:
        gravity: wp.vec3,
        root_position: wp.array[wp.vec3],
        joint_offset: wp.array2d[wp.vec3],
        joint_frame: wp.array2d[wp.mat33],
        body_mass: wp.array2d[float],
        body_com: wp.array2d[wp.vec3],
        body_inertia: wp.array2d[wp.mat33],
        joint_armature: wp.array2d[float],
        # State in:
        q_in: wp.array2d[float],
        qd_in: wp.array2d[float],
        tau_in: wp.array2d[float],
        # out:
        qdd_out: wp.array2d[float],
    ):
        v = wp.tid()
        q = vec_n()
        qd = vec_n()
        for i in range(wp.static(n)):
            q[i] = q_in[v, i]
            qd[i] = qd_in[v, i]
        rot_rows, pos, axis = funcs.forward_kinematics(root_position[v], joint_offset, joint_frame, v, q)
        rel = funcs.relative_positions(pos, root_position[v])
        moment = funcs.joint_moments(rel, axis)
        mass, first_moment, inertia_rows = funcs.body_inertias(body_mass, body_com, body_inertia, v, rot_rows, rel)
        bias = funcs.bias_forces(gravity, mass, first_moment, inertia_rows, qd, axis, moment)
        mass_c, first_moment_c, inertia_rows_c = funcs.composite_inertias(mass, first_moment, inertia_rows)
        m = funcs.mass_matrix(mass_c, first_moment_c, inertia_rows_c, axis, moment)
        rhs = vec_n()
        for i in range(wp.static(n)):
            m[i, i] = m[i, i] + joint_armature[v, i]
            rhs[i] = tau_in[v, i] - bias[i]
        low, inv_diag = funcs.factor_spd(m)
        qdd = funcs.solve_factored(low, inv_diag, rhs)
        for i in range(wp.static(n)):
            qdd_out[v, i] = qdd[i]

    return _forward_kinematics, _forward_dynamics
