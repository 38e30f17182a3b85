"""Layer 0: what every other layer uses: the user-facing error, atomic file writes, rotations, masks.
Imports nothing from the package."""
