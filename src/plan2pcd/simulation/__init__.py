"""Simulated buildings and LiDAR scans.

- :mod:`~plan2pcd.simulation.scene`: the true building (walls, boxes, shelving, stairways, meshes) and its triangles;
- :mod:`~plan2pcd.simulation.lidar`: LiDAR models (the VLP-16 by default);
- :mod:`~plan2pcd.simulation.raycast`: scans cast in a scene with Open3D;
- :mod:`~plan2pcd.simulation.trajectory`: trajectories, their sampled poses and clearance checks;
- :mod:`~plan2pcd.simulation.run`: a simulated drive and the files ``plan2pcd simulate`` writes;
- :mod:`~plan2pcd.simulation.base`: the models' base and reading them from YAML.
"""
