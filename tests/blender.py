"""Blender, as its Python module ``bpy``, run in a child process for the tests that check our files with its
own importers and exporters (bpy bundles its own USD, which must not meet pxr's or Warp in one process)."""

import importlib.util
import subprocess
import sys

import pytest

BPY_MISSING = importlib.util.find_spec("bpy") is None
"""Whether bpy is not installed for this Python (the Blender tests skip)."""


def run_blender(script, *args, cwd=None) -> None:
    """Run the Python file ``script``, which imports bpy, with ``args`` in a child process; skip without bpy,
    and fail with the tail of its error output if it fails."""
    if BPY_MISSING:
        pytest.skip("bpy (Blender as a Python module) is not installed for this Python")
    done = subprocess.run([sys.executable, str(script), *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
