"""Every tolerance usdsmile uses, in one place (relative to the face's size).

"Face size" along an axis is the facial distance unit of that axis (see
:mod:`usdsmile.core.params`), so every tolerance here is unit-free.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    #: paper mode: a neutral coordinate smaller than this fraction of the face
    #: unit of its axis is "near zero": the ratio (Xi - X0) / X0 is undefined
    #: or amplifies noise (J.x = K.x = 0 and LD.y = -0.04 in the paper's Table 4).
    paper_near_zero: float = 0.02
    #: a facial distance unit smaller than this fraction of the key points'
    #: extent means a degenerate face (all key points coincide, closed eyes...).
    degenerate_unit: float = 1e-3
    #: O must lie within this fraction of the eye separation of the midpoint
    #: of the inner eye corners.
    origin: float = 1e-3
    #: a bound key point must sit within this fraction of the eye separation
    #: of its bound mesh position (else the mesh was re-sculpted under it).
    binding: float = 1e-3
    #: left/right pairs must mirror about the YZ plane within this fraction of
    #: the eye separation (a warning: real faces are not symmetric).
    mirror: float = 0.05
    #: parameters larger than this in magnitude are implausible (a warning);
    #: the paper's printed LD.y = 5.64 is one.
    implausible_parameter: float = 2.0
    #: parameters larger than this are an error: no face moves that far (a key point
    #: 100 face widths away); commands refuse such sets (usdsmile.core.checks).
    max_parameter: float = 100.0
    #: head rotation components beyond this many degrees are implausible.
    max_rotation_deg: float = 60.0
    #: the face frame's rotation must be orthonormal to this precision.
    orthonormal: float = 1e-6
    #: stored smiling positions, and the key-point offsets of a baked smile,
    #: must equal the parameters applied to the neutral face within this
    #: fraction of the eye separation (usdsmile validate: smile-consistent,
    #: bake-consistent).
    consistency: float = 1e-4


TOLERANCES = Tolerances()

#: closed lips pressed together may cross: J (upper lip) may sit this far below K, in eye
#: widths (an eye's corner-to-corner distance); author --auto and validate's face-frame agree.
#: ICT's "wide" identity crosses by 0.020 at rest (0.47 mm, its Multi-PIE inner-lip points);
#: an upside-down frame puts J a lip height (0.3-0.8 eye widths) below K.
LIPS_CROSS = 0.05
