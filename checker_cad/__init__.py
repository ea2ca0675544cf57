"""checker_cad: checkerboard patterns with black rectangles, for CAD and fabrication."""

__version__ = "0.1.0"
