"""Pictures of smiles: scene data (no VTK), pyvista drawing, contact sheets, the inspect command.

pyvista, VTK and OpenImageIO are imported inside the functions that draw or write images.
"""
