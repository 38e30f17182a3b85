"""Rigid-body kinematics and dynamics of a revolute kinematic tree, one Warp thread per variant.

The tree's shape (parents, joint axes, which joints are actuated, which body holds each stick) is
fixed when the kernels are built: :func:`articulation_funcs` returns ``wp.func`` s specialised for
one :class:`Topology`, with every loop over bodies unrolled by ``wp.static``. Per-variant numbers
(lengths, masses, inertias, gains) are read from the model arrays at run time.

Conventions: body ``i`` is moved by joint ``i``; ``parents[i] < i`` (-1 is the fixed root). Body
frame ``i`` is ``R_parent · joint_frame_i · Rot(axis_i, q_i)`` placed at
``p_parent + R_parent · joint_offset_i`` (a root body at ``root_position + joint_offset_i``). The
dynamics take body positions relative to ``root_position`` (:func:`relative_positions`): spatial
quantities are about it, in world axes (see :mod:`.math`), so the joints that sit there (a
shoulder's three) move about the origin and their terms in ``p × a`` are known to vanish at
compile time.
"""


import functools
from typing import NamedTuple

import warp as wp

from .math import (
    inertia_about_origin,
    inertia_apply_angular,
    inertia_apply_linear,
    rotate_about_axis,
    rotate_inertia,
    rotate_principal_inertia,
)

__all__ = ["ArticulationFuncs", "Topology", "articulation_funcs"]

wp.set_module_options({"enable_backward": False})


class Topology(NamedTuple):
    """Compile-time shape of a character's kinematic tree.

    Attributes:
        parents: Parent body of each body (-1: the fixed root), length dof_count, ``parents[i] < i``.
        axes: Joint axis of each joint, as (axis index 0/1/2 for x/y/z of the joint frame, sign ±1).
        actuated: Whether each joint is driven by the controller (False: a passive DOF, e.g. the
            grip fulcrum, which only has its spring to a rest angle).
        stick_bodies: The body that carries each hand's stick, length hand_count.
        massive: Whether each body has mass (False: a massless link between co-located joints,
            such as the shoulder's first two; the dynamics skip its inertia).
        aligned: Whether each joint's frame is its parent body's (an identity ``joint_frame``;
            the kinematics skip the product with it).
        coincident: Whether each joint sits at its parent body's origin (a zero ``joint_offset``,
            as between co-located joints; the kinematics skip the offset).
        principal: Whether each body's inertia is diagonal in its frame (its principal axes are
            the body's, as for the limb segments and the stick; the dynamics rotate three moments
            instead of a full tensor).
    """

    parents: tuple[int, ...]
    axes: tuple[tuple[int, int], ...]
    actuated: tuple[bool, ...]
    stick_bodies: tuple[int, ...]
    massive: tuple[bool, ...]
    aligned: tuple[bool, ...]
    coincident: tuple[bool, ...]
    principal: tuple[bool, ...]

    @property
    def dof_count(self) -> int:
        return len(self.parents)

    @property
    def hand_count(self) -> int:
        return len(self.stick_bodies)

    def ancestors(self, body: int) -> "tuple[int, ...]":
        """Bodies from ``body`` up to the root, ``body`` included."""
        chain = []
        while body >= 0:
            chain.append(body)
            body = self.parents[body]
        return tuple(chain)

    def related(self, i: int, j: int) -> bool:
        """Whether one of bodies ``i``, ``j`` is an ancestor of the other (mass-matrix sparsity)."""
        return i in self.ancestors(j) or j in self.ancestors(i)

    def hand_dofs(self, hand: int) -> tuple[bool, ...]:
        """Per joint: whether it is an actuated joint that moves ``hand``'s stick (the IK unknowns)."""
        chain = self.ancestors(self.stick_bodies[hand])
        return tuple(self.actuated[i] and i in chain for i in range(self.dof_count))


class ArticulationFuncs(NamedTuple):
    """The ``wp.func`` s and local types specialised for one topology."""

    vec_n: type
    mat_nn: type
    mat_n3: type
    mat_3n3: type
    body_rotation: wp.Function
    forward_kinematics: wp.Function
    stick_point: wp.Function
    stick_jacobian: tuple[wp.Function, ...]
    ik_jacobian: tuple[wp.Function, ...]
    body_inertias: wp.Function
    bias_forces: wp.Function
    composite_inertias: wp.Function
    mass_matrix: wp.Function
    relative_positions: wp.Function
    joint_moments: wp.Function
    gravity_torques: wp.Function
    factor_spd: wp.Function
    solve_factored: wp.Function


@functools.cache
def articulation_funcs(topology: Topology) -> ArticulationFuncs:
    """Build (once per topology) the kinematics and dynamics functions for ``topology``."""
    n = topology.dof_count
    parents = topology.parents
    massive = topology.massive
    aligned = topology.aligned
    coincident = topology.coincident
    principal = topology.principal
    # joints at the root's position (the dynamics' origin), and bodies whose origin point stands
    # still: their motion axes are (a, 0)
    at_origin = []
    for i in range(n):
        at_origin.append(coincident[i] and (parents[i] < 0 or at_origin[parents[i]]))
    at_origin = tuple(at_origin)
    axis_index = tuple(a for a, _ in topology.axes)
    axis_sign = tuple(float(s) for _, s in topology.axes)
    ancestors = tuple(topology.ancestors(i) for i in range(n))
    related = tuple(tuple(topology.related(i, j) for j in range(n)) for i in range(n))
    vec_n = wp.types.vector(n, dtype=float)
    mat_nn = wp.types.matrix(shape=(n, n), dtype=float)
    mat_n3 = wp.types.matrix(shape=(n, 3), dtype=float)
    mat_3n3 = wp.types.matrix(shape=(3 * n, 3), dtype=float)

    @wp.func
    def body_rotation(rot_rows: mat_3n3, i: int) -> wp.mat33:
        """Rotation of body ``i`` from the stacked rows returned by ``forward_kinematics``."""
        return wp.matrix_from_rows(rot_rows[3 * i], rot_rows[3 * i + 1], rot_rows[3 * i + 2])

    @wp.func
    def forward_kinematics(
        # Model:
        root_position: wp.vec3,
        joint_offset: wp.array2d[wp.vec3],
        joint_frame: wp.array2d[wp.mat33],
        v: int,
        # State in:
        q: vec_n,
    ):
        """World pose of every body and world axis of every joint.

        Returns:
            rot_rows: Body rotations, rows ``3i..3i+2`` are ``R_i`` (3·dof_count, 3).
            pos: Body origins (= joint points) [m], (dof_count, 3).
            axis: Joint axes in world coordinates, (dof_count, 3).
        """
        rot_rows = mat_3n3()
        pos = mat_n3()
        axis = mat_n3()
        for i in range(wp.static(n)):
            if wp.static(parents[i] >= 0):
                r_parent = body_rotation(rot_rows, wp.static(parents[i]))
                if wp.static(coincident[i]):
                    pos[i] = pos[wp.static(parents[i])]
                else:
                    pos[i] = pos[wp.static(parents[i])] + r_parent * joint_offset[v, i]
                if wp.static(aligned[i]):
                    r_joint = r_parent
                else:
                    r_joint = r_parent * joint_frame[v, i]
            else:
                if wp.static(coincident[i]):
                    pos[i] = root_position
                else:
                    pos[i] = root_position + joint_offset[v, i]
                if wp.static(aligned[i]):
                    r_joint = wp.identity(3, dtype=float)
                else:
                    r_joint = joint_frame[v, i]
            axis[i] = wp.static(axis_sign[i]) * wp.vec3(
                r_joint[0, wp.static(axis_index[i])],
                r_joint[1, wp.static(axis_index[i])],
                r_joint[2, wp.static(axis_index[i])],
            )
            r_body = rotate_about_axis(r_joint, wp.static(axis_index[i]), wp.static(axis_sign[i]), q[i])
            rot_rows[3 * i] = r_body[0]
            rot_rows[3 * i + 1] = r_body[1]
            rot_rows[3 * i + 2] = r_body[2]
        return rot_rows, pos, axis

    @wp.func
    def stick_point(rot_rows: mat_3n3, pos: mat_n3, body: int, offset: wp.vec3) -> wp.vec3:
        """World position [m] of a point at ``offset`` [m] in the frame of ``body``."""
        return pos[body] + body_rotation(rot_rows, body) * offset

    def _make_point_jacobian(mask: tuple[bool, ...]):
        @wp.func
        def point_jacobian(pos: mat_n3, axis: mat_n3, point: wp.vec3):
            """Columns ``∂point/∂q_i = a_i × (point − p_i)`` for the joints in the mask (others zero).

            Returns the Jacobian's transpose, shape (dof_count, 3)."""
            jac_t = mat_n3()
            for i in range(wp.static(n)):
                if wp.static(mask[i]):
                    jac_t[i] = wp.cross(axis[i], point - pos[i])
            return jac_t

        return point_jacobian

    @wp.func
    def body_inertias(
        # Model:
        body_mass: wp.array2d[float],
        body_com: wp.array2d[wp.vec3],
        body_inertia: wp.array2d[wp.mat33],
        v: int,
        # State in:
        rot_rows: mat_3n3,
        rel: mat_n3,
    ):
        """Each body's spatial inertia about the root, in world axes, from root-relative body origins
        ``rel`` [m] (:func:`relative_positions`): mass [kg] (dof_count,), first moment [kg·m]
        (dof_count, 3) and rotational inertia rows [kg·m²] (3·dof_count, 3); zero for massless links."""
        mass = vec_n()
        first_moment = mat_n3()
        inertia_rows = mat_3n3()
        for i in range(wp.static(n)):
            if wp.static(massive[i]):
                r_body = body_rotation(rot_rows, i)
                m = body_mass[v, i]
                com = rel[i] + r_body * body_com[v, i]
                if wp.static(principal[i]):
                    inertia_w = rotate_principal_inertia(r_body, body_inertia[v, i])
                else:
                    inertia_w = rotate_inertia(r_body, body_inertia[v, i])
                inertia_o = inertia_about_origin(m, com, inertia_w)
                mass[i] = m
                first_moment[i] = m * com
                inertia_rows[3 * i] = inertia_o[0]
                inertia_rows[3 * i + 1] = inertia_o[1]
                inertia_rows[3 * i + 2] = inertia_o[2]
        return mass, first_moment, inertia_rows

    @wp.func
    def bias_forces(
        gravity: wp.vec3,
        # Bodies (body_inertias):
        mass: vec_n,
        first_moment: mat_n3,
        inertia_rows: mat_3n3,
        # State in:
        qd: vec_n,
        axis: mat_n3,
        moment: mat_n3,
    ) -> vec_n:
        """Recursive Newton–Euler bias ``c(q, q̇)``: Coriolis, centrifugal and gravity torques [N·m],
        from the bodies' inertias about the root and the joints' motion axes ``(axis, moment)``
        (:func:`joint_moments`)."""
        vel_w = mat_n3()
        vel_v = mat_n3()
        acc_w = mat_n3()
        acc_v = mat_n3()
        force_n = mat_n3()
        force_f = mat_n3()
        for i in range(wp.static(n)):
            # joint motion S_i q̇_i with S_i = (a_i, p_i × a_i)
            jw = axis[i] * qd[i]
            if wp.static(parents[i] >= 0):
                pw = vel_w[wp.static(parents[i])]
                pv = vel_v[wp.static(parents[i])]
                paw = acc_w[wp.static(parents[i])]
                pav = acc_v[wp.static(parents[i])]
            else:
                pw = wp.vec3(0.0)
                pv = wp.vec3(0.0)
                paw = wp.vec3(0.0)
                pav = -gravity
            w = pw + jw
            # a_i = a_parent + v_i ×m (S_i q̇_i)
            aw = paw + wp.cross(w, jw)
            if wp.static(at_origin[i]):  # S_i = (a_i, 0) and the body's origin point stands still
                vv = wp.vec3(0.0)
                av = pav
            else:
                jv = moment[i] * qd[i]
                vv = pv + jv
                av = pav + wp.cross(w, jv) + wp.cross(vv, jw)
            vel_w[i] = w
            vel_v[i] = vv
            acc_w[i] = aw
            acc_v[i] = av
            if wp.static(massive[i]):  # f_i = I a + v ×f (I v); a massless link's is zero
                h = first_moment[i]
                inertia_o = wp.matrix_from_rows(inertia_rows[3 * i], inertia_rows[3 * i + 1], inertia_rows[3 * i + 2])
                if wp.static(at_origin[i]):
                    iv_n = inertia_o * w
                    iv_f = wp.cross(w, h)
                    force_n[i] = inertia_apply_angular(h, inertia_o, aw, av) + wp.cross(w, iv_n)
                else:
                    iv_n = inertia_apply_angular(h, inertia_o, w, vv)
                    iv_f = inertia_apply_linear(mass[i], h, w, vv)
                    force_n[i] = inertia_apply_angular(h, inertia_o, aw, av) + wp.cross(w, iv_n) + wp.cross(vv, iv_f)
                force_f[i] = inertia_apply_linear(mass[i], h, aw, av) + wp.cross(w, iv_f)
        bias = vec_n()
        for k in range(wp.static(n)):
            i = wp.static(n - 1 - k)
            if wp.static(at_origin[i]):
                bias[i] = wp.dot(axis[i], force_n[i])
            else:
                bias[i] = wp.dot(axis[i], force_n[i]) + wp.dot(moment[i], force_f[i])
            if wp.static(parents[i] >= 0):
                force_n[wp.static(parents[i])] = force_n[wp.static(parents[i])] + force_n[i]
                force_f[wp.static(parents[i])] = force_f[wp.static(parents[i])] + force_f[i]
        return bias

    @wp.func
    def composite_inertias(mass: vec_n, first_moment: mat_n3, inertia_rows: mat_3n3):
        """Sum each body's spatial inertia over its subtree (leaf to root): the composite inertias."""
        mass_c = mass
        first_moment_c = first_moment
        inertia_rows_c = inertia_rows
        for k in range(wp.static(n)):
            i = wp.static(n - 1 - k)
            if wp.static(parents[i] >= 0):
                p = wp.static(parents[i])
                mass_c[p] = mass_c[p] + mass_c[i]
                first_moment_c[p] = first_moment_c[p] + first_moment_c[i]
                for r in range(3):
                    inertia_rows_c[3 * p + r] = inertia_rows_c[3 * p + r] + inertia_rows_c[3 * i + r]
        return mass_c, first_moment_c, inertia_rows_c

    @wp.func
    def mass_matrix(mass_c: vec_n, first_moment_c: mat_n3, inertia_rows_c: mat_3n3, axis: mat_n3, moment: mat_n3) -> mat_nn:
        """Joint-space mass matrix ``M(q)`` [kg·m²] from composite inertias about the root (armature not
        included)."""
        m_out = mat_nn()
        for j in range(wp.static(n)):
            inertia_o = wp.matrix_from_rows(
                inertia_rows_c[3 * j], inertia_rows_c[3 * j + 1], inertia_rows_c[3 * j + 2]
            )
            if wp.static(at_origin[j]):
                f_n = inertia_o * axis[j]
                f_f = wp.cross(axis[j], first_moment_c[j])
            else:
                f_n = inertia_apply_angular(first_moment_c[j], inertia_o, axis[j], moment[j])
                f_f = inertia_apply_linear(mass_c[j], first_moment_c[j], axis[j], moment[j])
            for a in range(wp.static(len(ancestors[j]))):
                i = wp.static(ancestors[j][a])
                if wp.static(at_origin[i]):
                    value = wp.dot(axis[i], f_n)
                else:
                    value = wp.dot(axis[i], f_n) + wp.dot(moment[i], f_f)
                m_out[i, j] = value
                m_out[j, i] = value
        return m_out

    @wp.func
    def relative_positions(pos: mat_n3, root: wp.vec3) -> mat_n3:
        """Body origins relative to ``root`` (the model's root position, the dynamics' origin) [m],
        shape (dof_count, 3); the rows of the joints that sit there stay zero."""
        rel = mat_n3()
        for i in range(wp.static(n)):
            if wp.static(not at_origin[i]):
                rel[i] = pos[i] - root
        return rel

    @wp.func
    def joint_moments(rel: mat_n3, axis: mat_n3) -> mat_n3:
        """Linear part ``p_i × a_i`` of each joint's motion axis ``S_i = (a_i, p_i × a_i)`` about the root
        [m] (zero for the joints at the root), from root-relative positions ``rel``."""
        moment = mat_n3()
        for i in range(wp.static(n)):
            if wp.static(not at_origin[i]):
                moment[i] = wp.cross(rel[i], axis[i])
        return moment

    @wp.func
    def gravity_torques(gravity: wp.vec3, mass_c: vec_n, first_moment_c: mat_n3, rel: mat_n3, axis: mat_n3) -> vec_n:
        """Joint torques [N·m] that hold the tree still against gravity (the gravity part of ``c``), from
        composite inertias about the root and root-relative body origins ``rel`` [m]."""
        g = vec_n()
        for i in range(wp.static(n)):
            if wp.static(at_origin[i]):
                g[i] = -wp.dot(axis[i], wp.cross(first_moment_c[i], gravity))
            else:
                g[i] = -wp.dot(axis[i], wp.cross(first_moment_c[i] - mass_c[i] * rel[i], gravity))
        return g

    @wp.func
    def factor_spd(a: mat_nn):
        """LDLᵀ of a symmetric positive-definite ``a``, skipping the entries that the tree's sparsity
        makes zero: the unit lower factor ``L`` and the pivots' reciprocals ``1/d``.

        The factorisation is a chain of dependent divisions; each pivot is one multiply-add after
        the previous reciprocal (the sums use ``L_ij d_j``, known before the division)."""
        low = mat_nn()
        scaled = mat_nn()  # L_ij d_j
        inv_diag = vec_n()
        for j in range(wp.static(n)):
            d = a[j, j]
            for k in range(wp.static(j)):
                if wp.static(related[j][k]):
                    d = d - scaled[j, k] * scaled[j, k] * inv_diag[k]
            inv_d = 1.0 / d
            inv_diag[j] = inv_d
            for i in range(wp.static(j + 1), wp.static(n)):
                if wp.static(related[i][j]):
                    s = a[i, j]
                    for k in range(wp.static(j)):
                        if wp.static(related[i][k] and related[j][k]):
                            s = s - low[i, k] * scaled[j, k]
                    scaled[i, j] = s
                    low[i, j] = s * inv_d
        return low, inv_diag

    @wp.func
    def solve_factored(low: mat_nn, inv_diag: vec_n, b: vec_n) -> vec_n:
        """Solve ``a x = b`` with ``a``'s factors from :func:`factor_spd`."""
        x = vec_n()
        for i in range(wp.static(n)):
            s = b[i]
            for k in range(wp.static(i)):
                if wp.static(related[i][k]):
                    s = s - low[i, k] * x[k]
            x[i] = s
        for i in range(wp.static(n)):
            x[i] = x[i] * inv_diag[i]
        for r in range(wp.static(n)):
            i = wp.static(n - 1 - r)
            s = x[i]
            for k in range(wp.static(i + 1), wp.static(n)):
                if wp.static(related[k][i]):
                    s = s - low[k, i] * x[k]
            x[i] = s
        return x

    funcs = ArticulationFuncs(
        vec_n=vec_n,
        mat_nn=mat_nn,
        mat_n3=mat_n3,
        mat_3n3=mat_3n3,
        body_rotation=body_rotation,
        forward_kinematics=forward_kinematics,
        stick_point=stick_point,
        stick_jacobian=tuple(
            _make_point_jacobian(tuple(i in topology.ancestors(b) for i in range(n))) for b in topology.stick_bodies
        ),
        ik_jacobian=tuple(_make_point_jacobian(topology.hand_dofs(h)) for h in range(topology.hand_count)),
        body_inertias=body_inertias,
        bias_forces=bias_forces,
        composite_inertias=composite_inertias,
        mass_matrix=mass_matrix,
        relative_positions=relative_positions,
        joint_moments=joint_moments,
        gravity_torques=gravity_torques,
        factor_spd=factor_spd,
        solve_factored=solve_factored,
    )
    return funcs
