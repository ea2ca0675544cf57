"""Array type aliases used across checker_cad (documentation of shapes and dtypes)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["Vertices", "Quads", "Points2D", "Lattice4D", "Mask"]

#: (n, 3) float64 vertex positions
Vertices = Annotated[NDArray[np.float64], Literal["N", 3]]
#: (m, 4) int64 quad faces
Quads = Annotated[NDArray[np.int64], Literal["M", 4]]
#: (k, 2) float64 planar points
Points2D = Annotated[NDArray[np.float64], Literal["K", 2]]
#: (k, 4) int64 exact lattice points (A, B, C, D) = (A + B sqrt3, C + D sqrt3)
Lattice4D = Annotated[NDArray[np.int64], Literal["K", 4]]
#: (n,) bool
Mask = NDArray[np.bool_]
