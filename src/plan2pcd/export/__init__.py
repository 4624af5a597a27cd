"""What robots and viewers load: Autoware's map folder, Nav2's occupancy map, PLY, preview pictures."""
