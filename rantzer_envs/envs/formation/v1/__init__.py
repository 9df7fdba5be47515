"""``formation_v1``: config, observation layout, episodes, numpy step kernels, batched engine, ParallelEnv."""
