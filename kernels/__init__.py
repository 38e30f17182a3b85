"""Warp kernels of warp-percussion (installed as ``warp_percussion.kernels``).

This package knows nothing of the host side: it only imports ``warp`` and its own modules.
"""
