"""Layer 7: the ``warp-percussion`` command line (``python -m warp_percussion.cli``) and its benchmarks."""

from .main import main

__all__ = ["main"]
