"""Every kernel of the package compiles for CUDA (NVRTC to PTX for sm_90), on a machine without a GPU.

NVRTC's time is mostly a fixed cost per module and its optimiser's, not what a kernel covers, so
the kernels are built for one small topology that emits every line of their source: two hands
(the second hand's membrane load), passive grip fulcrums, an actuated joint in a hand's chain (the
IK) and one outside both (which tracks its reference angle even in hybrid mode). The hybrid,
membrane-coupled step with swinging plates is the superset of the step kernel's code (the joint,
uncoupled and fixed-plate variants only drop static branches of it); the path-IK kernel (with a butt task), the query kernels and the
membrane module complete the set. The modules are compiled at NVRTC's optimisation level 1 (what
is checked is that they compile: the front end and code generation are the same) by two worker
processes side by side (about 5 s of wall time and 9 s of CPU here, from an empty kernel cache).
"""

import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import warp as wp
from warp_percussion.kernels import modal
from warp_percussion.kernels.articulation import Topology
from warp_percussion.kernels.ik import ik_path_kernel
from warp_percussion.kernels.queries import query_kernels
from warp_percussion.kernels.step import step_kernel

COVERING_TOPOLOGY = Topology(
    parents=(-1, 0, -1, -1),
    axes=((1, -1), (1, 1), (0, -1), (2, 1)),
    actuated=(True, False, False, True),
    stick_bodies=(1, 2),
    massive=(False, True, True, True),
    aligned=(True, False, True, False),
    coincident=(False, False, True, False),
    principal=(True, True, False, True),
)
"""Hand 0: an actuated massless link holding its stick through a passive fulcrum; hand 1: a stick on a
passive joint of its own; and an actuated joint in neither hand's chain."""
OPTIMIZATION_LEVEL = 1
GROUPS = (("step",), ("path_ik", "forward_kinematics", "forward_dynamics", "modal"))
"""What each worker compiles (the step kernel alone takes about as long as the rest)."""


def _module(name: str):
    """The Warp module of the named kernel(s), built for :data:`COVERING_TOPOLOGY`."""
    if name == "step":
        return step_kernel(COVERING_TOPOLOGY, "hybrid", coupled=True, swing=True).module
    if name == "path_ik":
        return ik_path_kernel(COVERING_TOPOLOGY, butt_rows=1).module  # with a butt task: every line
    if name == "modal":
        return wp.get_module(modal.__name__)
    kinematics, dynamics = query_kernels(COVERING_TOPOLOGY)
    return (kinematics if name == "forward_kinematics" else dynamics).module


def _compile(names: tuple[str, ...]) -> dict[str, int]:
    """Compile the named modules to PTX in a fresh process; return how many .ptx files each wrote.

    NVRTC's automatic precompiled headers are off: a fresh process gains nothing from them, and
    NVRTC leaves each process's (77 MB) in the system temporary folder, which filled CI's disk."""
    wp.config.quiet = True
    wp.config.use_precompiled_headers = False
    written = {}
    for name in names:
        with tempfile.TemporaryDirectory() as out:
            module = _module(name)
            module.options["optimization_level"] = OPTIMIZATION_LEVEL
            wp.compile_aot_module(module, arch=90, use_ptx=True, module_dir=out)
            written[name] = len(list(Path(out).rglob("*.ptx")))
    return written


def test_every_kernel_compiles_to_ptx():
    """NVRTC turns the step kernel (every branch), the path IK, both query kernels and the membrane kernels into
    PTX for arch 90."""
    with ProcessPoolExecutor(max_workers=len(GROUPS)) as pool:
        written = {k: v for part in pool.map(_compile, GROUPS) for k, v in part.items()}
    assert sorted(written) == sorted(n for g in GROUPS for n in g)
    assert all(count >= 1 for count in written.values()), written
