"""rantzer_envs: Gymnasium and PettingZoo environments, baselines and an auditor for Rantzer navigation."""

__version__ = "0.1.0"
