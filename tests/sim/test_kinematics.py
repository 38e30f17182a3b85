"""Forward kinematics against an independent NumPy implementation; the tip Jacobian against finite differences."""

import numpy as np
import pytest

import warp_percussion as wpc
from warp_percussion.sim.io import build_model
from warp_percussion.sim.kinematics import model_forward_kinematics

FK_TOL = 2e-5  # [m] float32 kernels vs float64 NumPy
JACOBIAN_TOL = 2e-3  # relative, float32 finite differences


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def numpy_tip(character, q: np.ndarray) -> np.ndarray:
    """Stick tip by chaining 4x4 homogeneous transforms, written independently of the kernels."""
    frames = []
    for joint, angle in zip(character.joints, q):
        t = np.eye(4)
        t[:3, :3] = joint.frame @ _rot(joint.axis[0], joint.axis[1] * angle)
        t[:3, 3] = joint.offset
        parent = frames[joint.parent] if joint.parent >= 0 else np.block(
            [[np.eye(3), character.root_position[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]
        )
        frames.append(parent @ t)
    stick = character.sticks[0]
    return (frames[stick.body] @ np.append(stick.tip, 1.0))[:3]


@pytest.mark.parametrize("params", [{}, {"stature": 1.55, "grip": "french"}, {"stature": 1.9, "fulcrum": False}])
def test_forward_kinematics_matches_numpy(device, params):
    """The kernels' tip position equals an independent homogeneous-transform chain on random postures."""
    c = wpc.load_character(**params)
    q = c.q_rest + np.random.default_rng(0).uniform(-0.8, 0.8, size=(32, c.dof_count))
    fk = wpc.forward_kinematics(c, q, device=device)
    expected = np.stack([numpy_tip(c, qi) for qi in q])
    assert np.abs(fk.tip[:, 0] - expected).max() < FK_TOL


def test_tip_jacobian_matches_central_differences(device):
    """∂tip/∂q from the kernels equals central finite differences of the NumPy forward kinematics."""
    c = wpc.load_character()
    rng = np.random.default_rng(1)
    for q in c.q_rest + rng.uniform(-0.5, 0.5, size=(8, c.dof_count)):
        jac = wpc.forward_kinematics(c, q, device=device).tip_jacobian[0]
        h = 1e-6
        fd = np.stack([(numpy_tip(c, q + h * e) - numpy_tip(c, q - h * e)) / (2 * h) for e in np.eye(c.dof_count)], 1)
        assert np.linalg.norm(jac - fd) / np.linalg.norm(fd) < JACOBIAN_TOL


def test_one_launch_on_a_batch_model_gives_each_variant_its_own_bodys_tips():
    """``model_forward_kinematics`` on a Model of three bodies (statures 1.55, 1.74, 1.92 m) puts each variant's
    tip where the independent NumPy chain of its own character does."""
    characters = [wpc.load_character(stature=s) for s in (1.55, 1.74, 1.92)]
    rng = np.random.default_rng(3)
    q = np.stack([c.q_rest + rng.uniform(-0.5, 0.5, c.dof_count) for c in characters])
    tips = model_forward_kinematics(build_model(characters), q).tip[:, 0]
    expected = np.stack([numpy_tip(c, qi) for c, qi in zip(characters, q)])
    assert np.abs(tips - expected).max() < FK_TOL
    assert np.linalg.norm(expected[2] - expected[0]) > 0.02  # the bodies really differ
