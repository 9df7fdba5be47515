"""Environment implementations: RantzerNav (Gymnasium) and the formation ParallelEnv (PettingZoo)."""
