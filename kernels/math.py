"""Small math used by every kernel: coordinate-axis rotations and spatial algebra about one origin.

Spatial vectors are kept as pairs of ``vec3`` in world axes, about an origin (the dynamics use the
articulation's root joint, :mod:`.articulation`). A motion ``(w, v)`` is an angular velocity and the
velocity of the body point that coincides with the origin; a force ``(n, f)`` is a moment about the
origin and a force. A spatial inertia about the origin is the triple
``(m, h, I_o)``: mass [kg], first moment ``h = m · c`` [kg·m] and rotational inertia about the
origin [kg·m²]. Sums of such triples are the composite inertias of the mass matrix.
"""

import warp as wp

__all__ = ["inertia_about_origin", "inertia_apply_angular", "inertia_apply_linear", "rotate_about_axis", "rotate_inertia",
           "rotate_principal_inertia"]

wp.set_module_options({"enable_backward": False})


@wp.func
def rotate_about_axis(r: wp.mat33, axis: int, sign: float, angle: float) -> wp.mat33:
    """``r · Rot(axis, sign · angle)`` for coordinate axis ``axis`` (0 = x, 1 = y, 2 = z) and angle [rad]:
    the product only mixes two columns of ``r`` (12 multiplies instead of a 3×3 product's 27)."""
    s = wp.sin(sign * angle)
    c = wp.cos(sign * angle)
    c0 = wp.vec3(r[0, 0], r[1, 0], r[2, 0])
    c1 = wp.vec3(r[0, 1], r[1, 1], r[2, 1])
    c2 = wp.vec3(r[0, 2], r[1, 2], r[2, 2])
    if axis == 0:
        return wp.matrix_from_cols(c0, c * c1 + s * c2, c * c2 - s * c1)
    if axis == 1:
        return wp.matrix_from_cols(c * c0 - s * c2, c1, s * c0 + c * c2)
    return wp.matrix_from_cols(c * c0 + s * c1, c * c1 - s * c0, c2)


@wp.func
def rotate_inertia(r: wp.mat33, inertia: wp.mat33) -> wp.mat33:
    """``r · inertia · rᵀ`` for a symmetric ``inertia`` [kg·m²]: only its six distinct entries are
    computed (45 multiplies instead of 54)."""
    a = r * inertia
    xy = wp.dot(a[0], r[1])
    xz = wp.dot(a[0], r[2])
    yz = wp.dot(a[1], r[2])
    return wp.mat33(wp.dot(a[0], r[0]), xy, xz, xy, wp.dot(a[1], r[1]), yz, xz, yz, wp.dot(a[2], r[2]))


@wp.func
def rotate_principal_inertia(r: wp.mat33, inertia: wp.mat33) -> wp.mat33:
    """``r · inertia · rᵀ`` for a diagonal ``inertia`` [kg·m²] (principal axes along the frame's): the
    three principal moments scale ``r``'s columns (27 multiplies instead of 45)."""
    d = wp.vec3(inertia[0, 0], inertia[1, 1], inertia[2, 2])
    a0 = wp.cw_mul(r[0], d)
    a1 = wp.cw_mul(r[1], d)
    xy = wp.dot(a0, r[1])
    xz = wp.dot(a0, r[2])
    yz = wp.dot(a1, r[2])
    return wp.mat33(wp.dot(a0, r[0]), xy, xz, xy, wp.dot(a1, r[1]), yz, xz, yz, wp.dot(wp.cw_mul(r[2], d), r[2]))


@wp.func
def inertia_about_origin(mass: float, com: wp.vec3, inertia_com: wp.mat33) -> wp.mat33:
    """Rotational inertia about the origin [kg·m²] of a body whose inertia about its
    centre of mass ``com`` [m] is ``inertia_com`` (both in world axes): the parallel-axis theorem."""
    c2 = wp.dot(com, com)
    return inertia_com + mass * (wp.mat33(c2, 0.0, 0.0, 0.0, c2, 0.0, 0.0, 0.0, c2) - wp.outer(com, com))


@wp.func
def inertia_apply_angular(h: wp.vec3, inertia_o: wp.mat33, w: wp.vec3, v: wp.vec3) -> wp.vec3:
    """Moment part ``I_o w + h × v`` of a spatial inertia times a motion."""
    return inertia_o * w + wp.cross(h, v)


@wp.func
def inertia_apply_linear(mass: float, h: wp.vec3, w: wp.vec3, v: wp.vec3) -> wp.vec3:
    """Force part ``m v − h × w`` of a spatial inertia times a motion."""
    return mass * v - wp.cross(h, w)
