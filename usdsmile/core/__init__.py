"""Pure numpy core of usdsmile (no ``pxr``, safe to import inside any DCC).

The face model (:mod:`~usdsmile.core.model`), the smile parameters
(:mod:`~usdsmile.core.params`), rotations, the face frame, the smile catalogue,
tolerances, the error classes, bake timing, key-point files and atomic file writes.
"""
