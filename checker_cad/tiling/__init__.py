"""2D rhombic tiling (paper Section 5): exact lattice, boundaries, placements, CP-SAT model."""
