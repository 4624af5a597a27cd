"""From a drawing to wall points: ink cleanup, the 2D voxel grid filter, extrusion, the survey. Pure."""
