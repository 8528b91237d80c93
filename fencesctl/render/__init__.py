"""Pictures (RGB uint8 arrays) of readings, grids and Fences."""
