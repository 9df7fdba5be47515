"""The formation ParallelEnv (PettingZoo): config, observation layout, physics, rendering."""
