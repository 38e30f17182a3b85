"""Building a character is cheap and exact: ``with_joint_values`` copies each joint without a
``dataclasses.replace`` and gives the joints ``replace`` gives, and ``topology`` (three whole-array
tests, one object per structure) equals the per-joint definition for every preset."""

import dataclasses
import sys

import numpy as np
import pytest
from warp_percussion.kernels.articulation import Topology

from warp_percussion.bodies.character import PLAYER_SPRING_SCALE, Joint, load_character, player_arm
from warp_percussion.core.errors import UserError

PRESETS = [("adult", {}), ("adult", {"fulcrum": False, "grip": "french"}), ("adult_two_hands", {}), ("drummer", {})]


def _same_joint(a: Joint, b: Joint) -> bool:
    """Field by field, arrays by value and dtype, numbers by type and bits."""
    for f in dataclasses.fields(Joint):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not (isinstance(y, np.ndarray) and x.dtype == y.dtype and np.array_equal(x, y)):
                return False
        elif type(x) is not type(y) or x != y:
            return False
    return True


def _per_joint_topology(character) -> Topology:
    """The topology by its definition, one joint at a time (as it was computed before)."""
    joints = character.joints
    return Topology(
        parents=tuple(j.parent for j in joints),
        axes=tuple(j.axis for j in joints),
        actuated=tuple(j.actuated for j in joints),
        stick_bodies=tuple(s.body for s in character.sticks),
        massive=tuple(j.mass > 0.0 for j in joints),
        aligned=tuple(bool(np.array_equal(j.frame, np.eye(3))) for j in joints),
        coincident=tuple(not np.any(j.offset) for j in joints),
        principal=tuple(bool(np.count_nonzero(j.inertia - np.diag(np.diag(j.inertia))) == 0) for j in joints),
    )


def _replace_calls(f) -> int:
    """How many times ``dataclasses.replace`` runs inside ``f()``."""
    calls = [0]

    def profile(frame, event, arg):
        if event == "call" and frame.f_code is dataclasses.replace.__code__:
            calls[0] += 1

    sys.setprofile(profile)
    try:
        f()
    finally:
        sys.setprofile(None)
    return calls[0]


@pytest.mark.parametrize("name, params", PRESETS)
def test_with_joint_values_gives_the_joints_replace_gives_with_one_replace_a_call(name, params):
    """Per-DOF and scalar values of several attributes: every joint equals ``dataclasses.replace``'s
    copy (numbers as Python floats), the original is untouched, and a call runs one ``replace``
    (of the character) however many joints it has."""
    c = load_character(name, **params)
    rng = np.random.default_rng(5)
    for attribute, values in (("ks", rng.uniform(1, 900, c.dof_count)), ("rest", 0.25), ("mass", rng.random(c.dof_count))):
        before = c.joint_values(attribute).copy()
        copy = c.with_joint_values(attribute, values)
        expected = [dataclasses.replace(j, **{attribute: float(x)})
                    for j, x in zip(c.joints, np.broadcast_to(values, (c.dof_count,)))]
        assert all(_same_joint(a, b) for a, b in zip(copy.joints, expected, strict=True))
        assert copy.sticks == c.sticks and copy.params is c.params and copy.name == c.name
        np.testing.assert_array_equal(c.joint_values(attribute), before)
    assert _replace_calls(lambda: c.with_joint_values("kd", 1.5)) == 1
    with pytest.raises(ValueError, match="not a per-joint number"):
        c.with_joint_values("offset", 0.0)


@pytest.mark.parametrize("name", ["adult", "drummer"])
def test_player_arm_scales_the_actuated_springs_only(name):
    """Every player, with and without a kept spring: the springs are the old whole-array formula's to
    the bit (``np.where(actuated, factor * values, values)``; the capture damping's factor is 2√2),
    every other field as the preset's, the passive joints the preset's own objects, and one
    ``replace`` in all."""
    c = load_character(name, stature=1.7)
    for player, factors in PLAYER_SPRING_SCALE.items():
        for keep in ((), ("kd",)):
            arm = player_arm(c, player, keep=keep)
            for key in ("ks", "kd"):
                factor = 1.0 if key in keep else factors[key]
                expected = np.where(c.actuated, factor * c.joint_values(key), c.joint_values(key))
                np.testing.assert_array_equal(arm.joint_values(key), expected, err_msg=f"{player} {key}")
            for a, b in zip(arm.joints, c.joints, strict=True):
                assert _same_joint(dataclasses.replace(a, ks=b.ks, kd=b.kd), b)
                assert a is b or b.actuated
    assert player_arm(c, "preset") is c
    assert _replace_calls(lambda: player_arm(c, "capture")) == 1


@pytest.mark.parametrize("name, params", PRESETS)
def test_topology_equals_the_per_joint_definition_and_is_shared_by_structure(name, params):
    """Every preset's topology equals the joint-by-joint definition; two statures share one object;
    a rotated joint frame, a moved joint, an off-diagonal inertia and a massless body each change it."""
    c = load_character(name, stature=1.70, **params)
    assert c.topology == _per_joint_topology(c)
    assert load_character(name, stature=1.78, **params).topology is c.topology
    k = 3  # a massive segment's body in every preset
    changes = {"frame": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
               "offset": np.array([0.0, 0.0, -0.01]) if not np.any(c.joints[k].offset) else np.zeros(3),
               "inertia": c.joints[k].inertia + np.array([[0.0, 1e-4, 0.0], [1e-4, 0.0, 0.0], [0.0, 0.0, 0.0]]),
               "mass": 0.0 if c.joints[k].mass > 0 else 1.0}
    for attribute, value in changes.items():
        joints = list(c.joints)
        joints[k] = dataclasses.replace(joints[k], **{attribute: value})
        changed = dataclasses.replace(c, joints=tuple(joints))
        assert changed.topology == _per_joint_topology(changed) != c.topology, attribute


@pytest.mark.parametrize("key", ["ks", "kd", "armature", "damping"])
def test_a_negative_or_missing_spring_value_is_refused_by_name(key):
    """The four per-DOF spring parameters are checked in one whole-array test: a negative or NaN value
    of any of them is a UserError naming that parameter and its values; zeros are accepted."""
    for bad in (-1.0, float("nan")):
        values = [1.0] * 6 + [bad]
        with pytest.raises(UserError, match=rf"parameter {key!r} must be finite and non-negative, got \[1.0, "):
            load_character("adult", **{key: values})
    assert load_character("adult", **{key: 0.0}).joint_values(key)[:7].tolist() == [0.0] * 7
