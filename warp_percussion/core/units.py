"""Length units: everything inside the package is SI (metres); these convert what comes in."""

__all__ = ["INCH", "LENGTH_UNITS"]

INCH = 0.0254
"""One inch [m] (drum sizes are given in inches)."""

LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": INCH}
"""Metres per unit, for capture files."""
