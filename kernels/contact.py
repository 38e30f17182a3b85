"""Stick tip against the drum: Hunt–Crossley normal force and regularised Coulomb friction.

The tip is a sphere of radius ``r_t``. The head is the disk ``|(x, y)| ≤ R`` of the plane through
``center`` with normal ``n``; the rim is a torus of tube radius ``r_r`` around the circle of radius
``R + r_r`` at height ``h_r`` above the head plane. For a penetration ``δ > 0`` and its rate ``δ̇``:

    f_n = max(0, k δ^1.5 (1 + c δ̇)),      f_t = −μ f_n v_t / sqrt(|v_t|² + v_ε²)

(docs/physics.md §5). Both surfaces can touch at once (a rim shot); their forces add.
"""


import warp as wp

__all__ = [
    "BELOW_HEAD",
    "SURFACE_HEAD",
    "SURFACE_RIM",
    "drum_force",
    "drum_gap",
    "drum_out_of_reach",
    "head_gap",
    "piece_side",
    "hunt_crossley",
    "rim_offset",
    "surface_force",
]

wp.set_module_options({"enable_backward": False})

BELOW_HEAD = 0.05
"""Depth [m] below the head plane beyond which the head no longer pushes (the tip came from the side)."""

SURFACE_HEAD = 0
SURFACE_RIM = 1


@wp.func
def hunt_crossley(stiffness: float, damping: float, depth: float, depth_rate: float) -> float:
    """Normal force [N] ``k δ^1.5 (1 + c δ̇)`` for depth ``δ`` [m] > 0, rate ``δ̇`` [m/s]; never pulls."""
    if depth <= 0.0:
        return 0.0
    return wp.max(stiffness * depth * wp.sqrt(depth) * (1.0 + damping * depth_rate), 0.0)


@wp.func
def surface_force(
    normal: wp.vec3,
    depth: float,
    velocity: wp.vec3,
    stiffness: float,
    damping: float,
    friction: float,
    friction_velocity: float,
) -> wp.vec3:
    """Force [N] on the tip from one surface with outward ``normal``, for tip ``velocity`` [m/s]."""
    normal_speed = wp.dot(velocity, normal)
    f_n = hunt_crossley(stiffness, damping, depth, -normal_speed)
    slip = velocity - normal_speed * normal
    scale = friction * f_n / wp.sqrt(wp.dot(slip, slip) + friction_velocity * friction_velocity)
    return f_n * normal - scale * slip


@wp.func
def head_gap(local: wp.vec3, radius: float, tip_radius: float) -> float:
    """Distance [m] from the tip sphere to the head surface (negative: penetration), for the tip
    centre at head coordinates ``local``; a large value off the head."""
    rho = wp.sqrt(local[0] * local[0] + local[1] * local[1])
    if rho > radius or local[2] < -BELOW_HEAD:
        return 1.0e6
    return local[2] - tip_radius


@wp.func
def rim_offset(local: wp.vec3, radius: float, rim_radius: float, rim_height: float) -> wp.vec3:
    """Vector [m] (head coordinates) from the nearest point of the rim's centre circle to the tip centre."""
    rho = wp.sqrt(local[0] * local[0] + local[1] * local[1])
    ring = radius + rim_radius
    cos_a = 1.0
    sin_a = 0.0
    if rho > 1.0e-9:
        cos_a = local[0] / rho
        sin_a = local[1] / rho
    return local - wp.vec3(ring * cos_a, ring * sin_a, rim_height)


@wp.func
def drum_out_of_reach(local: wp.vec3, tip_radius: float, radius: float, rim_radius: float, rim_height: float,
                      reach: float) -> bool:
    """Whether the tip sphere (centre at head coordinates ``local``) is certainly farther than
    ``reach`` [m] from the head and the rim: bounds of :func:`drum_gap` without its square roots (the
    vertical and radial distances to the rim's circle bound the distance to it), with a micrometre
    to spare for rounding."""
    reach = reach + 1.0e-6
    rho2 = local[0] * local[0] + local[1] * local[1]
    head_far = local[2] - tip_radius >= reach or rho2 > radius * radius or local[2] < -BELOW_HEAD
    rim_reach = reach + rim_radius + tip_radius
    ring = radius + rim_radius + rim_reach
    rim_far = wp.abs(local[2] - rim_height) >= rim_reach or rho2 >= ring * ring
    return head_far and rim_far


@wp.func
def drum_gap(local: wp.vec3, tip_radius: float, radius: float, rim_radius: float, rim_height: float) -> float:
    """Smallest distance [m] between the tip sphere (centre at head coordinates ``local``) and the
    head or rim (negative in contact)."""
    rim = rim_offset(local, radius, rim_radius, rim_height)
    return wp.min(head_gap(local, radius, tip_radius), wp.length(rim) - rim_radius - tip_radius)


@wp.func
def piece_side(frame: wp.mat33, center: wp.vec3, tip: wp.vec3, two_sided: int):
    """The axes (rows u, v, n) a tip at ``tip`` [m] meets a piece by, and the tip centre in them: the
    piece's own, or for a plate struck from below (``two_sided``, the tip under its plane) the axes
    turned over about u, so that its underside is a surface like its top."""
    local = frame * (tip - center)
    if two_sided == 1 and local[2] < 0.0:
        flipped = wp.matrix_from_rows(wp.vec3(frame[0, 0], frame[0, 1], frame[0, 2]),
                                      -wp.vec3(frame[1, 0], frame[1, 1], frame[1, 2]),
                                      -wp.vec3(frame[2, 0], frame[2, 1], frame[2, 2]))
        return flipped, wp.vec3(local[0], -local[1], -local[2])
    return frame, local


@wp.func
def drum_force(
    local: wp.vec3,
    velocity: wp.vec3,
    tip_radius: float,
    frame: wp.mat33,
    radius: float,
    rim_radius: float,
    rim_height: float,
    head_stiffness: float,
    head_damping: float,
    rim_stiffness: float,
    rim_damping: float,
    friction: float,
    friction_velocity: float,
    head_shift: float,
    head_speed: float,
):
    """Contact of the tip (centre at head coordinates ``local`` [m], world ``velocity`` [m/s]) with
    the drum whose head axes ``u, v, n`` are the rows of ``frame``.

    The head under the tip is displaced by ``head_shift`` [m] along its normal and moves at
    ``head_speed`` [m/s] (both 0 for a still head; the membrane's motion under two-way coupling):
    its penetration, rate and slip are measured against the moving head. The rim stays put.
    Returns the head's and the rim's force on the tip [N] (world frame), each zero when that
    surface is not touched.
    """
    normal = wp.vec3(frame[2, 0], frame[2, 1], frame[2, 2])
    f_head = wp.vec3(0.0)
    f_rim = wp.vec3(0.0)
    head = head_gap(local - wp.vec3(0.0, 0.0, head_shift), radius, tip_radius)
    if head < 0.0:
        f_head = surface_force(normal, -head, velocity - head_speed * normal, head_stiffness, head_damping, friction,
                               friction_velocity)
    rim = rim_offset(local, radius, rim_radius, rim_height)
    rim_distance = wp.length(rim)
    rim_depth = rim_radius + tip_radius - rim_distance
    if rim_depth > 0.0 and rim_distance > 1.0e-9:
        f_rim = surface_force(wp.transpose(frame) * (rim / rim_distance), rim_depth, velocity, rim_stiffness,
                              rim_damping, friction, friction_velocity)
    return f_head, f_rim
