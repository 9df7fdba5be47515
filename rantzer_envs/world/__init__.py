"""The shared world of the tasks: discs, walls, sensing, lidar, swept contacts and the pymunk backend."""
