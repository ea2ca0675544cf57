"""The bounds of every option that appears in more than one place: one definition, no imports.

The command line's argument types (:mod:`checker_cad.cli._args`) and the pipeline's checks both
read these, so that ``optimize --ratios`` and ``panelize --ratio`` refuse the same values.
"""

from __future__ import annotations

__all__ = [
           "DEFAULT_MAX_QUADS",
           "DEPTH_LIMIT",
           "RATIO_LIMIT",
           "RATIO_MAX",
           "RATIO_MIN",
           "SEED_MAX",
           "STYLE_WEIGHT_MAX",
]

#: a black rectangle's aspect ratio (diagonal ratio target) lies in [1/RATIO_LIMIT, RATIO_LIMIT]:
#: 1000 times longer than wide is no panel
RATIO_LIMIT = 1e3
RATIO_MIN = 1.0 / RATIO_LIMIT
RATIO_MAX = RATIO_LIMIT

#: the tiler's style weight is an integer objective coefficient: beyond this CP-SAT's int64
#: objective overflows on large domains ("internal error" at 1e18)
STYLE_WEIGHT_MAX = 10_000

#: random seeds (CP-SAT and numpy want a non-negative 31-bit integer)
SEED_MAX = 2**31 - 1

#: control quads a command builds before refusing (``--max-quads``; panelize and demo)
DEFAULT_MAX_QUADS = 500_000

#: the demo facade's bulge, in mm, is a finite number of at most this size
DEPTH_LIMIT = 1e7
