"""A kernel built by :func:`~warp_percussion.kernels.cache.cached_kernel` is loaded by a warm process
without generating its code, and a record is used only for the code it was made from.

Each play is a fresh process on a kernel cache of its own, launching a kernel whose ``wp.static``
reads its loop variable (as the step's unrolled joint loops do: Warp can only hash such a kernel
after generating its code). Warp's ``ModuleBuilder`` (its code generator) is counted there.
"""

import functools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import warp as wp
from warp_percussion.kernels import cache
from warp_percussion.kernels.cache import cached_kernel

CHILD = """
import json, sys
import warp as wp
wp.config.quiet = True
wp.config.kernel_cache_dir = sys.argv[1]
wp.init()
from warp._src import context
builds = []
generate = context.ModuleBuilder.__init__
def counted(self, *args, **kwargs):
    builds.append(1)
    generate(self, *args, **kwargs)
context.ModuleBuilder.__init__ = counted
sys.path.insert(0, sys.argv[3])
from test_cache import weighted_kernel
kernel = weighted_kernel(tuple(json.loads(sys.argv[2])))
out = wp.zeros(3, dtype=float, device="cpu")
wp.launch(kernel, dim=3, inputs=[out], device="cpu")
print(json.dumps({"values": out.numpy().tolist(), "builds": len(builds)}))
"""


@functools.cache
def weighted_kernel(weights: tuple[float, ...]) -> wp.Kernel:
    """``out[i] = (i + 1) Σ_j weights[j]``, the weights read by ``wp.static`` of the loop variable."""
    n = len(weights)

    @cached_kernel((weights,))
    def weighted(out: wp.array[float]):
        i = wp.tid()
        total = float(0.0)
        for j in range(wp.static(n)):
            total += wp.static(weights[j]) * float(i + 1)
        out[i] = total

    return weighted


def _play(cache_dir: Path, weights) -> dict:
    """Launch ``weighted_kernel(weights)`` in a fresh process on ``cache_dir``: its values and builds."""
    done = subprocess.run([sys.executable, "-c", CHILD, str(cache_dir), json.dumps(list(weights)),
                           str(Path(__file__).parent)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _expected(weights) -> list[float]:
    return [(i + 1) * sum(weights) for i in range(3)]  # small integers: exact in float32


def test_warm_process_generates_no_code(tmp_path):
    """The first process generates the code (to hash it, then to compile it) and records the hashes;
    the second loads the binary with no code generated, and computes the same values. Other weights
    (other code from the same source) are not served the first weights' binary; with the binaries
    removed from the cache, a record still gives the right values: the binary is compiled again,
    with no code generated only to hash it."""
    cold = _play(tmp_path, (1.0, 2.0))
    assert cold["builds"] >= 1 and cold["values"] == _expected((1.0, 2.0))
    assert len(list(tmp_path.glob(f"*/{cache.MEMO_FOLDER}/*.json"))) == 1
    assert _play(tmp_path, (1.0, 2.0)) == {"values": cold["values"], "builds": 0}
    other = _play(tmp_path, (3.0, 4.0))
    assert other["builds"] >= 1 and other["values"] == _expected((3.0, 4.0))
    for folder in tmp_path.glob("*/wp_*"):  # Warp keeps them in a folder per version
        shutil.rmtree(folder)
    assert _play(tmp_path, (1.0, 2.0)) == {"values": _expected((1.0, 2.0)), "builds": 1}  # the compile alone


def test_key_follows_sources_arguments_and_options(tmp_path):
    """The record's key changes with a byte of any source in the kernel's folder, with the factory's
    arguments and with the module options."""
    folder = tmp_path / "kernels_copy"
    folder.mkdir()
    source = folder / "toy.py"
    source.write_text("def f():\n    pass\n")
    namespace = {}
    exec(compile(source.read_text(), str(source), "exec"), namespace)
    f = namespace["f"]
    module = wp.get_module("test_cache_key")
    base = cache.memo_key(f, (1,), module)
    assert cache.memo_key(f, (2,), module) != base
    (folder / "other.py").write_text("X = 1\n")
    cache._source_digest.cache_clear()
    assert cache.memo_key(f, (1,), module) != base
    changed = cache.memo_key(f, (1,), module)
    saved = dict(module.options)
    try:
        module.options["max_unroll"] = 1
        assert cache.memo_key(f, (1,), module) != changed
    finally:
        module.options.update(saved)
        cache._source_digest.cache_clear()
