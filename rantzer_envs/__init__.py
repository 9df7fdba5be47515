"""rantzer_envs: Gymnasium and PettingZoo environments, baselines and an auditor for Rantzer navigation.

Importing the package only registers the environments (idempotently), so that
``gymnasium.make("RantzerNav-v0")`` works.
"""

from rantzer_envs.registration import register_envs

__version__ = "0.1.0"

register_envs()
