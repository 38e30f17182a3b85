"""Controllers: reference sampling, PD joint springs (eq. 2) and the Damped-Least-Squares IK step (eq. 1)."""


import warp as wp

from .articulation import ArticulationFuncs, Topology

__all__ = ["limit_torque", "make_dls_step", "pd_torque", "reference_frame", "reference_tip"]

wp.set_module_options({"enable_backward": False})


@wp.func
def reference_frame(time: float, rate: float, frame_count: int):
    """Frame index and blend weight that interpolate a reference sampled at ``rate`` [Hz] at ``time`` [s]."""
    u = time * rate
    i0 = wp.clamp(int(wp.floor(u)), 0, frame_count - 2)
    blend = wp.clamp(u - float(i0), 0.0, 1.0)
    return i0, blend


@wp.func
def reference_tip(ref_tip: wp.array3d[wp.vec3], r: int, i0: int, blend: float, hand: int) -> wp.vec3:
    """Reference ``r``'s tip [m] of ``hand`` between frames ``i0`` and ``i0 + 1`` (:func:`reference_frame`)."""
    return (1.0 - blend) * ref_tip[r, i0, hand] + blend * ref_tip[r, i0 + 1, hand]


@wp.func
def pd_torque(ks: float, kd: float, target: float, q: float, qd: float) -> float:
    """Joint spring of eq. 2: ``τ = ks (θ_T − θ_S) − kd θ̇_S`` [N·m]."""
    return ks * (target - q) - kd * qd


@wp.func
def limit_torque(stiffness: float, lower: float, upper: float, q: float) -> float:
    """Soft anatomical limit: a one-sided spring [N·m] outside ``[lower, upper]`` [rad]."""
    if q < lower:
        return stiffness * (lower - q)
    if q > upper:
        return stiffness * (upper - q)
    return 0.0


def make_dls_step(topology: Topology, funcs: ArticulationFuncs, hand: int):
    """The eq. 1 step for one hand, specialised for its joints.

    The returned ``wp.func`` gives ``ΔΘ = λ J⁺_μ (X_T − X_S) + (I − J⁺_μ J) k_ns (Θ_rest − Θ_S)``
    with ``J⁺_μ = Jᵀ (J Jᵀ + μ² I)⁻¹``, over the actuated joints that move the hand's stick
    (zero elsewhere, so passive DOF such as the fulcrum keep their current values).
    """
    n = topology.dof_count
    mask = topology.hand_dofs(hand)
    jacobian = funcs.ik_jacobian[hand]
    vec_n = funcs.vec_n

    @wp.func
    def dls_step(
        pos: funcs.mat_n3,
        axis: funcs.mat_n3,
        tip: wp.vec3,
        tip_target: wp.vec3,
        q: vec_n,
        q_rest: vec_n,
        gain: float,
        damping: float,
        nullspace_gain: float,
    ) -> vec_n:
        jac_t = jacobian(pos, axis, tip)
        jjt = wp.mat33(0.0)
        for i in range(wp.static(n)):
            if wp.static(mask[i]):
                jjt = jjt + wp.outer(jac_t[i], jac_t[i])
        inv = wp.inverse(jjt + damping * damping * wp.identity(3, dtype=float))
        y_task = inv * (tip_target - tip)
        pull = vec_n()
        pull_task = wp.vec3(0.0)
        for i in range(wp.static(n)):
            if wp.static(mask[i]):
                pull[i] = nullspace_gain * (q_rest[i] - q[i])
                pull_task = pull_task + jac_t[i] * pull[i]
        y_pull = inv * pull_task
        delta = vec_n()
        for i in range(wp.static(n)):
            if wp.static(mask[i]):
                delta[i] = gain * wp.dot(jac_t[i], y_task) + pull[i] - wp.dot(jac_t[i], y_pull)
        return delta

    return dls_step
