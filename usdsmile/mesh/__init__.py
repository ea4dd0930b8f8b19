"""Pure numpy/scipy triangle-mesh code (no ``pxr``).

Topology and normals, OBJ reading, opening a face's eyes and mouth, Loop subdivision,
the deformation (operators, static regions, solvers, basis cache, the basis itself),
smile shapes on a mesh, and surface snapping.
"""
