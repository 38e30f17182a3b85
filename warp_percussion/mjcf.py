"""MJCF export of a :class:`~warp_percussion.character.Character`, for MuJoCo and Pinocchio."""

from __future__ import annotations

import numpy as np

from .character import GRAVITY, LINK_INERTIA, LINK_MASS, Character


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


def character_to_mjcf(character: Character, *, timestep: float = 1.0e-3) -> str:
    """The MJCF text of ``character`` (see :meth:`Character.to_mjcf`)."""
    joints = character.joints
    children: dict[int, list[int]] = {}
    for i, joint in enumerate(joints):
        children.setdefault(joint.parent, []).append(i)
    stick_of = {s.body: s for s in character.sticks}

    def body_xml(i: int, depth: int) -> list[str]:
        j = joints[i]
        pad = "  " * depth
        roots_in_world = len(children.get(-1, [])) == 1
        offset = j.offset + (character.root_position if j.parent < 0 and roots_in_world else 0.0)
        axis = np.zeros(3)
        axis[j.axis[0]] = j.axis[1]
        inertia = j.inertia
        full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
        lines = [f'{pad}<body name="{j.name}" pos="{_fmt(offset)}" quat="{_fmt(_quat_wxyz(j.frame))}">']
        spring = "" if j.actuated else f' stiffness="{j.ks:.10g}" springref="{j.rest:.10g}"'
        lines.append(
            f'{pad}  <joint name="{j.name}" type="hinge" axis="{_fmt(axis)}" range="{j.lower:.10g} {j.upper:.10g}"'
            f' limited="true" armature="{j.armature:.10g}" damping="{j.damping + (0.0 if j.actuated else j.kd):.10g}"'
            f"{spring}/>"
        )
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
                 f'      <inertial pos="0 0 0" mass="{LINK_MASS:.10g}" diaginertia="{_fmt([LINK_INERTIA] * 3)}"/>']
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
            *world,
            "  </worldbody>",
            "  <actuator>",
            *actuators,
            "  </actuator>",
            "</mujoco>",
            "",
        ]
    )
