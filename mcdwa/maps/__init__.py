"""Maps: the occupancy grid and its clearance field, file formats, the suite, the bundled maps."""
