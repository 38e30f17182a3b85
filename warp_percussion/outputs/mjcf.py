"""MJCF export of a :class:`~warp_percussion.bodies.character.Character`, for MuJoCo and Pinocchio."""

from __future__ import annotations

import numpy as np

from ..bodies.character import GRAVITY, Character

__all__ = ["RIM_SEGMENTS", "ROOT_MASS", "character_to_mjcf", "drum_geoms"]


def _fmt(values) -> str:
    return " ".join(f"{float(x):.10g}" for x in np.ravel(values))


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    m = rotation
    w = np.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2.0
    x = np.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2.0
    y = np.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2.0
    z = np.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2.0
    x = np.copysign(x, m[2, 1] - m[1, 2])
    y = np.copysign(y, m[0, 2] - m[2, 0])
    z = np.copysign(z, m[1, 0] - m[0, 1])
    return np.array([w, x, y, z])


RIM_SEGMENTS = 24
"""Capsules that approximate the rim's torus in MJCF (which has no torus geom)."""


def drum_geoms(drum) -> list[str]:
    """Static worldbody geoms of a drum: the head (a thin cylinder), the rim (a ring of capsules)
    and the shell (a visual-only cylinder under the head)."""
    frame = drum.frame()  # rows u, v, n: columns of the head's rotation matrix
    rotation = frame.T
    quat = _fmt(_quat_wxyz(rotation))
    n = frame[2]
    head_thickness = 0.001
    lines = [
        f'    <geom name="drum_head" type="cylinder" pos="{_fmt(drum.center - 0.5 * head_thickness * n)}"'
        f' quat="{quat}" size="{drum.radius:.10g} {0.5 * head_thickness:.10g}" rgba="0.9 0.88 0.8 1"/>',
        f'    <geom name="drum_shell" type="cylinder" pos="{_fmt(drum.center - (head_thickness + 0.5 * drum.shell_depth) * n)}"'
        f' quat="{quat}" size="{drum.radius:.10g} {0.5 * drum.shell_depth:.10g}" contype="0" conaffinity="0"'
        ' rgba="0.55 0.1 0.1 1"/>',
    ]
    ring = drum.radius + drum.rim_radius
    angles = np.linspace(0.0, 2.0 * np.pi, RIM_SEGMENTS + 1)
    points = [drum.center + ring * (np.cos(a) * frame[0] + np.sin(a) * frame[1]) + drum.rim_height * n for a in angles]
    for k in range(RIM_SEGMENTS):
        lines.append(
            f'    <geom name="drum_rim_{k}" type="capsule" fromto="{_fmt(points[k])} {_fmt(points[k + 1])}"'
            f' size="{drum.rim_radius:.10g}" rgba="0.75 0.75 0.78 1"/>'
        )
    return lines


ROOT_MASS = 1.0e-3
"""Mass [kg] of the fixed body that carries several chains (two arms): Pinocchio wants an inertia on
every body it reads; a fixed body does not move, so it never enters the dynamics."""


def character_to_mjcf(character: Character, *, timestep: float = 1.0e-3, drum=None) -> str:
    """An MJCF model of ``character`` with the same kinematics, inertias, armature, damping, limits
    and springs.

    Every body has an explicit ``<inertial>`` (Pinocchio does not derive masses from geoms). A
    massless link between co-located joints (zero offset and frame to its one child) is no body of
    its own, as MuJoCo requires moving bodies to have mass: its joint goes into its child's body,
    before the child's own (MuJoCo and Pinocchio apply a body's joints in order, which is the same
    chain). Each actuated joint gets a ``position`` actuator with ``kp = ks`` and ``kv = kd``;
    passive joints (the grip fulcrum) get their spring as joint ``stiffness`` / ``springref``. With
    a :class:`~warp_percussion.bodies.drum.Drum`, its head and rim are static geoms that collide
    with the stick tips (MuJoCo's own soft contact, not this package's Hunt–Crossley law).
    """
    joints = character.joints
    children: dict[int, list[int]] = {}
    for i, joint in enumerate(joints):
        children.setdefault(joint.parent, []).append(i)
    stick_of = {s.body: s for s in character.sticks}
    topology = character.topology  # the kernels skip the same massless links

    def merges(i: int) -> bool:
        """Whether massless body ``i`` is a link that its one child's body absorbs."""
        kids = children.get(i, [])
        return (not topology.massive[i] and i not in stick_of and len(kids) == 1
                and topology.coincident[kids[0]] and topology.aligned[kids[0]])

    def joint_xml(j, pad: str) -> str:
        axis = np.zeros(3)
        axis[j.axis[0]] = j.axis[1]
        spring = "" if j.actuated else f' stiffness="{j.ks:.10g}" springref="{j.rest:.10g}"'
        return (f'{pad}  <joint name="{j.name}" type="hinge" axis="{_fmt(axis)}" range="{j.lower:.10g} {j.upper:.10g}"'
                f' limited="true" armature="{j.armature:.10g}" damping="{j.damping + (0.0 if j.actuated else j.kd):.10g}"'
                f"{spring}/>")

    def body_xml(i: int, depth: int) -> list[str]:
        first = joints[i]
        chain = [i]
        while merges(chain[-1]):
            chain.append(children[chain[-1]][0])
        i, j = chain[-1], joints[chain[-1]]
        pad = "  " * depth
        roots_in_world = len(children.get(-1, [])) == 1
        offset = first.offset + (character.root_position if first.parent < 0 and roots_in_world else 0.0)
        inertia = j.inertia
        full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
        lines = [f'{pad}<body name="{j.name}" pos="{_fmt(offset)}" quat="{_fmt(_quat_wxyz(first.frame))}">']
        lines.extend(joint_xml(joints[k], pad) for k in chain)
        lines.append(f'{pad}  <inertial pos="{_fmt(j.com)}" mass="{j.mass:.10g}" fullinertia="{_fmt(full)}"/>')
        if j.length > 0 and i not in stick_of:
            lines.append(
                f'{pad}  <geom type="capsule" fromto="0 0 0 0 0 {-j.length:.10g}" size="{max(j.radius, 1e-3):.10g}"'
                ' contype="0" conaffinity="0"/>'
            )
        if i in stick_of:
            s = stick_of[i]
            lines.append(
                f'{pad}  <geom name="stick_{s.hand}" type="capsule" fromto="{_fmt(s.butt)} {_fmt(s.tip)}"'
                f' size="{s.radius:.10g}" contype="0" conaffinity="0"/>'
            )
            lines.append(
                f'{pad}  <site name="tip_{s.hand}" pos="{_fmt(s.tip)}" size="{s.tip_radius:.10g}"/>'
            )
            if drum is not None:  # the tip sphere meets the drum's geoms; the arm does not collide
                lines.append(
                    f'{pad}  <geom name="tip_{s.hand}" type="sphere" pos="{_fmt(s.tip)}" size="{s.tip_radius:.10g}"'
                    ' mass="0"/>'
                )
        for c in children.get(i, []):
            lines.extend(body_xml(c, depth + 1))
        lines.append(f"{pad}</body>")
        return lines

    roots = children.get(-1, [])
    if len(roots) == 1:
        world = body_xml(roots[0], 2)
    else:  # several chains (two arms): one fixed body at the root position carries them all, as
        # Pinocchio's MJCF parser only follows the first body of the worldbody
        world = [f'    <body name="root" pos="{_fmt(character.root_position)}">',  # fixed: no joint
                 f'      <inertial pos="0 0 0" mass="{ROOT_MASS:.10g}" diaginertia="{_fmt([ROOT_MASS * 1e-4] * 3)}"/>']
        for root in roots:
            world.extend(body_xml(root, 3))
        world.append("    </body>")
    actuators = [
        f'    <position name="{j.name}" joint="{j.name}" kp="{j.ks:.10g}" kv="{j.kd:.10g}"/>'
        for j in joints
        if j.actuated
    ]
    return "\n".join(
        [
            f'<mujoco model="{character.name}">',
            '  <compiler angle="radian" inertiafromgeom="false"/>',
            f'  <option timestep="{timestep:.10g}" gravity="{_fmt(GRAVITY)}" integrator="implicitfast"/>',
            "  <worldbody>",
            *(drum_geoms(drum) if drum is not None else []),
            *world,
            "  </worldbody>",
            "  <actuator>",
            *actuators,
            "  </actuator>",
            "</mujoco>",
            "",
        ]
    )
