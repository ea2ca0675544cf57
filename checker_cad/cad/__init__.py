"""CAD-facing objects above the pipeline: the viewer helper :func:`show`.

Imported lazily: ``import checker_cad.cad`` loads no CAD kernel until a function runs.
"""

from checker_cad.cad.show import show, show_layers

__all__ = ["show", "show_layers"]
