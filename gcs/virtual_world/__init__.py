"""Virtual obstacle world (DESIGN §5): obstacles, geofence, voxel map, collision checks, simulated sensors."""
