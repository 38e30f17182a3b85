"""Every simulator kernel module compiles for CUDA (PTX for sm_90) even on a machine without a GPU.

NVRTC takes about a minute per fully unrolled step module here, so the modules are compiled by
one worker process per core.
"""

import os
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import warp as wp

MODULES = ("step:hybrid:coupled", "step:joint", "step:hybrid", "queries:kinematics", "queries:dynamics", "ik:butt")
"""The longest first (the two-way membrane coupled step takes ~2 min of NVRTC here)."""


def _compile(name: str) -> int:
    """Compile one module to PTX in a fresh process; return how many .ptx files it wrote."""
    from warp_percussion.kernels.ik import ik_path_kernel
    from warp_percussion.kernels.queries import query_kernels
    from warp_percussion.kernels.step import step_kernel

    import warp_percussion as wpc

    wp.config.quiet = True
    topology = wpc.load_character().topology
    kind, which, *options = name.split(":")
    if kind == "step":
        kernel = step_kernel(topology, which, coupled="coupled" in options)
    elif kind == "ik":
        kernel = ik_path_kernel(topology, butt_rows=1)  # the performer's: tips and the butt's height
    else:
        kernel = query_kernels(topology)[0 if which == "kinematics" else 1]
    out = tempfile.mkdtemp()
    wp.compile_aot_module(kernel.module, arch=90, use_ptx=True, module_dir=out)
    return len(list(Path(out).rglob("*.ptx")))


def test_simulator_kernel_modules_compile_to_ptx():
    """NVRTC turns the step modules (both modes, and the membrane-coupled one), the query modules and
    the path-IK module into PTX for arch 90."""
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        written = dict(zip(MODULES, pool.map(_compile, MODULES)))
    assert all(count >= 1 for count in written.values()), written
