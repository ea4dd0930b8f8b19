"""The numbers that define a deformation basis (all part of its cache key).

Read them as ``settings.NAME`` at call time, so a test or a bench may patch one.
"""

from __future__ import annotations

from typing import Sequence

#: a key point's binding: (vertex indices, weights); its position is sum(w_i * p_i)
Handle = tuple[Sequence[int], Sequence[float]]


#: bump when anything changes the numbers a basis holds (part of the cache key)
METHOD_VERSION = "usdsmile.deform/biharmonic/4"
#: free vertices up to which the bi-Laplacian is factorised directly
DIRECT_MAX_FREE = 60_000
#: the subdivision-Galerkin solve works on the finest ancestor with at most this many vertices
REDUCED_TARGET = 30_000
#: any other large mesh solves on a decimated proxy of about this many vertices (at 110k
#: points, renumbered, with the hero's smile: 30k 1.2 %, 40k 0.63 %, 50k 0.62 % of the
#: largest offset off the direct solve; bench/transfer.py)
PROXY_TARGET = 40_000
#: above this many times PROXY_TARGET used points the proxy's decimation starts from
#: vectorised star-collapse rounds (``collapse.py``, ~4x a round) that leave no fewer than
#: PREPASS_TO x PROXY_TARGET free vertices
PREPASS_FROM = 4.0
PREPASS_TO = 1.5
#: regulariser relative to the energy's scale (keeps the system definite)
REGULARISER = 1e-10
#: cotangents are clamped to this magnitude (degenerate triangles)
COT_MAX = 1e3
#: default static band: this fraction of the distance from the outline to the nearest handle
STATIC_BAND = 0.25
#: default "far" distance: this multiple of the handles' spread (max pairwise distance)
STATIC_FAR = 0.8

METHODS = ("biharmonic",)
