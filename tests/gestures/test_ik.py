"""The batched path IK (one Warp thread per path): the solution it replaced, batching, optimality."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from warp_percussion.bodies.character import load_character
from warp_percussion.gestures.ik import IKSettings, solve_ik_paths
from warp_percussion.gestures.performer import PerformerParams, design
from warp_percussion.sim.kinematics import forward_kinematics

BEFORE = Path(__file__).parent / "data" / "ik_before_issue12.npz"
"""Two well-posed performer paths (``NAME_tip``, ``_butt``, ``_normal``, ``_posture``, ``_weights``) and
the joint angles [rad] (``NAME_q``) that the NumPy ``solve_ik_path`` before issue 12 (commit eacae6c:
coarse frames, then Jacobi refinement, one FK launch per iteration) gave for them. The paths are
stored, so the comparison does not move when the performer's strokes change."""
CASES = {"german_pp_center": "german", "american_piston": "american"}


@dataclass(frozen=True)
class StoredPath:
    """One stored IK problem: what :func:`solve` reads of a performer design."""

    character: object
    tip: np.ndarray
    butt: np.ndarray
    normal: np.ndarray
    posture: np.ndarray
    weights: np.ndarray


@pytest.fixture(scope="module")
def designs():
    with np.load(BEFORE) as z:
        return {name: StoredPath(load_character("adult", grip=grip),
                                 *(z[f"{name}_{key}"] for key in ("tip", "butt", "normal", "posture", "weights")))
                for name, grip in CASES.items()}


def solve(designs_, settings=None):
    return solve_ik_paths([d.character for d in designs_], [d.tip for d in designs_],
                          butt_paths=[d.butt for d in designs_], butt_axes=[d.normal[None] for d in designs_],
                          postures=[d.posture for d in designs_], weights=[d.weights for d in designs_],
                          settings=settings or IKSettings())


def test_batched_ik_matches_the_solver_it_replaced(designs):
    """The batched kernel gives the old NumPy solver's joint angles within 1e-3 rad on two stored paths, with tips (by the independent FK kernel) and butts on target within 0.1 mm."""
    with np.load(BEFORE) as z:
        before = {name: z[f"{name}_q"] for name in CASES}
    solved = solve(list(designs.values()))
    for (name, d), solution in zip(designs.items(), solved):
        assert np.abs(solution.q - before[name]).max() < 1.0e-3, name
        tips = forward_kinematics(d.character, solution.q).tip  # the independent FK kernel
        assert np.linalg.norm(tips - d.tip, axis=-1).max() < 1.0e-4, name
        assert solution.butt_error.max() < 1.0e-4, name


def test_a_path_solves_to_the_same_bits_alone_or_in_a_batch(snare, designs):
    """A path solved in a batch with others gives bitwise the angles it gets alone."""
    tall = design(load_character("adult", grip="french", stature=1.85), snare,
                  PerformerParams(strokes=2, duration=1.0, dynamics="f", tempo=130.0))
    batch = solve([designs["german_pp_center"], tall, designs["american_piston"]])
    alone = solve([tall])[0]
    assert batch[1].q.shape == alone.q.shape == (tall.tip.shape[0], tall.character.dof_count)
    assert np.array_equal(batch[1].q, alone.q) and np.array_equal(batch[1].butt, alone.butt)


def null_space_residual(d, q, settings):
    """Per frame, the part of the posture pull (blended with the neighbours' mean) [rad·√weight] left in
    the null space of the tip and butt tasks, with the FK kernel's tip Jacobian and a
    finite-difference butt Jacobian, in NumPy; joints at a limit excluded."""
    c = d.character
    n = c.dof_count
    j_tip = forward_kinematics(c, q).tip_jacobian[:, 0]  # (frames, 3, n)
    h = 1.0e-3
    j_butt = np.stack([(forward_kinematics(c, q + h * np.eye(n)[i]).butt[:, 0] @ d.normal
                        - forward_kinematics(c, q - h * np.eye(n)[i]).butt[:, 0] @ d.normal) / (2 * h)
                       for i in range(n)], axis=-1)[:, None]  # (frames, 1, n)
    lower = c.joint_values("lower") + 0.02
    upper = c.joint_values("upper") - 0.02
    free = c.actuated & (q > lower + 1e-3) & (q < upper - 1e-3)
    scale = np.where(free, 1.0 / np.sqrt(d.weights), 0.0)
    stacked = np.concatenate([j_tip, j_butt], axis=1) * scale[:, None, :]
    projector = np.eye(n) - np.linalg.pinv(stacked) @ stacked
    neighbours = 0.5 * (np.vstack([q[:1], q[:-1]]) + np.vstack([q[1:], q[-1:]]))
    goal = (1 - settings.smoothing) * d.posture + settings.smoothing * neighbours
    pull = np.where(free, (goal - q) * np.sqrt(d.weights), 0.0)
    return np.linalg.norm(np.einsum("fij,fj->fi", projector, pull), axis=1)


def test_the_solution_is_a_fixed_point_of_the_prioritised_step(designs):
    """Tips and butts on target and nothing left for the posture to do inside their null space; a
    solve cut short (no smoothing sweeps, one iteration per frame) is caught by the same check."""
    d = designs["german_pp_center"]
    settings = IKSettings()
    solution = solve([d], settings)[0]
    residual = null_space_residual(d, solution.q, settings)
    assert solution.tip_error.max() < 1e-4 and solution.butt_error.max() < 1e-4
    assert np.median(residual) < 1e-4 and residual.max() < 1e-3
    short = IKSettings(first_iterations=4, frame_iterations=1, smoothing_sweeps=0)
    cut = null_space_residual(d, solve([d], short)[0].q, short)
    assert cut.max() > 1e-3
