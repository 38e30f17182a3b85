"""The command starts on what it needs: importing the package and the CLI loads no heavy or optional
package, and a warm ``run`` loads its kernels from Warp's cache without generating their code.

Each check is a fresh process (what a user's command is); the times themselves belong to the
benchmark (``warp-percussion bench`` prints the whole command's), not to a test.
"""

import json
import subprocess
import sys

HEAVY = ("bpy", "c3d", "duckdb", "ezc3d", "imageio", "librosa", "matplotlib", "mido", "mujoco", "pandas",
         "pinocchio", "polars", "pxr", "pyarrow", "pyvista", "ray", "scipy", "soundfile", "threadpoolctl", "tqdm")
"""Third-party packages the package and the command import only in the functions that need them."""

TABLES = ("pandas", "pyarrow")
"""What a run itself needs beyond Warp and NumPy: its strike and metrics tables are DataFrames."""

RUN = ["run", "french-legato", "-o", "variants=1", "--quiet"]

CHILD = """
import contextlib, io, json, sys
heavy = set(json.loads(sys.argv[1]))
import warp_percussion, warp_percussion.cli.main
imported = sorted(heavy & {name.split(".")[0] for name in sys.modules})
from warp._src import context
builds = []
generate = context.ModuleBuilder.__init__
def counted(self, *args, **kwargs):
    builds.append(self)
    generate(self, *args, **kwargs)
context.ModuleBuilder.__init__ = counted
main = sys.modules["warp_percussion.cli.main"].main
with contextlib.redirect_stdout(io.StringIO()):
    status = main(json.loads(sys.argv[2]))
after = sorted(heavy & {name.split(".")[0] for name in sys.modules})
print(json.dumps({"imported": imported, "status": status, "builds": len(builds), "after_run": after}))
"""


def _fresh_process(argv: list[str]) -> dict:
    """Import the package and the CLI in a new interpreter, then run ``main(argv)`` there."""
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(HEAVY), json.dumps(argv)], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_import_loads_no_heavy_package():
    """``import warp_percussion, warp_percussion.cli.main`` imports none of :data:`HEAVY` (``list`` runs
    and imports none either)."""
    out = _fresh_process(["list"])
    assert out["imported"] == [] and out["status"] == 0
    assert out["after_run"] == []


def test_warm_run_generates_no_kernel_code():
    """After one run (which compiles or loads the kernels and records their hashes), a one-variant
    ``run`` in a fresh process generates no kernel code at all (Warp's code generator is never
    constructed: every kernel comes from the cache as it is), and imports nothing heavy but the
    tables' DataFrame packages."""
    assert _fresh_process(RUN)["status"] == 0
    warm = _fresh_process(RUN)
    assert warm["status"] == 0 and warm["builds"] == 0, warm
    assert set(warm["after_run"]) <= set(TABLES), warm
