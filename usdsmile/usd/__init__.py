"""Everything in usdsmile that imports ``pxr``.

The schema plugin (:mod:`~usdsmile.usd.plugin`), the rig reader and writer
(:mod:`~usdsmile.usd.usdio`), UsdSkel blend shapes (:mod:`~usdsmile.usd.skel`), bakes
(:mod:`~usdsmile.usd.animate`), a face asset's deformation basis (:mod:`~usdsmile.usd.basis`),
in-place edits (:mod:`~usdsmile.usd.edit`), OpenUSD validators and the schema generator.

Importing this package registers the usdSmile schema plugin (once), so it is known
before any stage is opened; the pure layers never import it.
"""

from usdsmile.usd.plugin import register_schema_plugin

register_schema_plugin()
