"""Motion-capture import: C3D, CSV and BVH readers and writers, track cleaning and strike detection.

Readers give clean, time-uniform tracks in metres, z up, right-handed; aligning them to the drum
and the character is a later step.

Each name has one home: import it from its module (``warp_percussion.mocap.c3d``, ``.csv``,
``.bvh``, ``.captures``, ``.cleaning``, ``.strikes``, ``.alignment``, ``.intent``, ``.importer``).
"""
