"""usdsmile: numerical, portable, checkable smiles for OpenUSD face assets.

The package is layered so that each layer imports only the ones above it:

* :mod:`usdsmile.core`     pure numpy: the model, parameters, rotations, the face frame,
                           the catalogue, tolerances, errors, timing, key-point files
* :mod:`usdsmile.mesh`     pure numpy/scipy: topology, subdivision, the deformation, surfaces
* :mod:`usdsmile.usd`      everything that imports ``pxr``: the schema plugin, reading and
                           writing rigs, UsdSkel, in-place edits, OpenUSD validators
* :mod:`usdsmile.validate` the rules of ``usdsmile validate``, findings, reports, the runner
* :mod:`usdsmile.preview`  pictures (pyvista, OpenImageIO): scenes, drawing, contact sheets
* :mod:`usdsmile.cli`      the ``usdsmile`` command, one thin module per command

The workflows (:mod:`usdsmile.author`, :mod:`usdsmile.measure`, :mod:`usdsmile.transfer`,
:mod:`usdsmile.bake`) sit at the top. Importing ``usdsmile`` or a pure module loads no
``pxr``; the usdSmile schema plugin registers when :mod:`usdsmile.usd` is first imported,
before any stage is opened. pyvista, VTK and OpenImageIO load only in the commands that draw.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
