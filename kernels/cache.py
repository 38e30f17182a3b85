"""Kernels that a warm process loads from Warp's cache without generating their code again.

Warp names a compiled module by a hash of its code. A kernel whose ``wp.static`` expressions read
loop variables (every loop unrolled over a character's joints) can only be hashed after its whole
code has been generated: ≈ 0.9 s for the step and 0.3 s for the IK on every start of a process,
even when the binary is in the cache (docs/performance.md, "Start-up"). :func:`cached_kernel`
records Warp's hashes in the cache under a key of everything the code is made from; a later
process hands them back to Warp and goes straight to loading the binary.
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
import weakref
from pathlib import Path

import numpy as np
import warp as wp
from warp._src.context import Module, ModuleHasher

from ..core import errors
from ..core.files import write_text

__all__ = ["BLOCK_DIMS", "MEMO_FOLDER", "cached_kernel", "memo_key", "memo_path"]

MEMO_FOLDER = "warp_percussion"
"""Folder in Warp's kernel cache that holds the recorded hashes, one JSON file per kernel."""

BLOCK_DIMS = (1, 256)
"""Block sizes whose hashes are recorded: a CPU launch's (1) and a CUDA launch's default (256)."""

_declared: dict[str, wp.Kernel] = {}
"""Kernels declared in this process, by :func:`memo_key` (a second declaration reuses the first)."""


@functools.cache
def _source_digest(path: str) -> bytes:
    """SHA-256 of the ``*.py`` files of folder ``path``, names and contents [32 B]."""
    digest = hashlib.sha256()
    for file in sorted(Path(path).glob("*.py")):
        digest.update(file.name.encode() + b"\0" + file.read_bytes() + b"\0")
    return digest.digest()


def memo_key(f, args: tuple, module: Module) -> str:
    """Hex SHA-256 of everything kernel function ``f``'s code is made from: the sources of
    ``kernels/``, ``core/`` (all that ``kernels/`` may import besides Warp and NumPy) and ``f``'s
    own folder, the factory's ``args`` (by ``repr``), ``module``'s resolved options and the Warp,
    NumPy and Python versions."""
    digest = hashlib.sha256()
    for folder in sorted({Path(__file__).parent, Path(errors.__file__).parent, Path(f.__code__.co_filename).parent}):
        digest.update(_source_digest(str(folder)))
    options = sorted(module.resolve_options(wp.config).items())
    for part in (f.__qualname__, repr(args), repr(options), wp.config.version, np.__version__, sys.version):
        digest.update(str(part).encode() + b"\0")
    return digest.hexdigest()


def memo_path(key: str) -> Path:
    """Where the hashes of the kernel with :func:`memo_key` ``key`` are recorded."""
    return Path(wp.config.kernel_cache_dir) / MEMO_FOLDER / f"{key}.json"


class _RecordedHasher(ModuleHasher):
    """A module's hashes as recorded, for Warp to read instead of hashing the module."""

    def __init__(self, module_hash: bytes, kernel: wp.Kernel, kernel_hash: bytes):  # not super(): that hashes
        self.hash = module_hash
        self.kernel_hashes = weakref.WeakKeyDictionary({kernel: kernel_hash})
        self.function_hashes = {}
        self.functions_in_progress = set()
        self.unique_kernels = {kernel_hash: kernel}


def _read_memo(path: Path) -> dict[int, tuple[bytes, bytes]] | None:
    """``{block size: (module hash, kernel hash)}`` recorded at ``path`` for every size of
    :data:`BLOCK_DIMS`, or None (no record, or an unreadable one)."""
    try:
        memo = json.loads(path.read_text())
        return {size: (bytes.fromhex(memo[str(size)][0]), bytes.fromhex(memo[str(size)][1])) for size in BLOCK_DIMS}
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None


def cached_kernel(args: tuple, **module_options):
    """Decorator: ``wp.kernel(enable_backward=False, module="unique", module_options=...)`` for a
    kernel that a factory called with ``args`` builds, with its hashes recorded for later processes.

    The kernel gets a module of its own. With a record under its :func:`memo_key`, Warp is handed
    the recorded hashes and loads (or, on a device not yet compiled for, builds) the binary they
    name; without one, Warp hashes the module as usual (generating its code) and the hashes are
    recorded. Any change to what the code is made from changes the key, so a record is never stale.
    """

    def wrap(f) -> wp.Kernel:
        module = Module(f.__name__, None)
        module.options.update(module_options)
        key = memo_key(f, args, module)
        if key in _declared:
            return _declared[key]
        module.name = f"{f.__name__}_{hashlib.sha256(repr((f.__qualname__, args)).encode()).hexdigest()[:8]}"
        kernel = wp.kernel(f, enable_backward=False, module=module)
        path = memo_path(key)
        recorded = _read_memo(path)
        if recorded is not None:
            for size, (module_hash, kernel_hash) in recorded.items():
                module.hashers[size] = _RecordedHasher(module_hash, kernel, kernel_hash)
                module.resolved_options[size] = module.resolve_options(wp.config, block_dim=size)
            kernel.hash = recorded[module.options["block_dim"]][1]
            module.has_unresolved_static_expressions = False
            kernel.adj.get_references()  # what a launch reads from the hashing pass (the launch dimension)
        else:
            memo = {}
            for size in BLOCK_DIMS:  # the first generates the code; the others only hash it
                module_hash = module.get_module_hash(size)
                memo[str(size)] = (module_hash.hex(), module.hashers[size].kernel_hashes[kernel].hex())
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                write_text(path, json.dumps(memo) + "\n")
            except (OSError, errors.UserError):
                pass  # a read-only cache: the next process hashes again
        _declared[key] = kernel
        return kernel

    return wrap
