"""Gymnasium registration of the rantzer_envs environments (idempotent; run at ``import rantzer_envs``).

* ``RantzerNav-v1`` (the current version) and ``RantzerNavFig1-v1``: local sensing (the ``K`` nearest
  obstacles in range, any number of obstacles per scene) and the arena walls in the observation.
* ``RantzerNav-v0`` and ``RantzerNavFig1-v0``: the frozen first version (every obstacle of the scene in the
  table, no walls), kept so that checkpoints trained on it keep working.

The ids differ only in the ``version`` keyword (a :class:`~rantzer_envs.envs.nav.config.NavConfig` field).
``RantzerNav-v*``: a new seeded random scene each reset; pass ``scene="paper-fig1"``,
  ``"paper-fig1-narrow"``, ``"gap-trap"``, a scene file or a ``NavScene`` (and any ``NavConfig`` field)
  as ``gymnasium.make`` kwargs.
* ``RantzerNavFig1-v*``: the paper's Figure 1 scene (``scene="paper-fig1"``) with ``dt=0.05``: the
  analytic controller is stiff in the 0.1-wide gaps; sampled once per step (``integrator="euler"``) at the
  default ``dt=0.1`` it collides at ``k_a = 0.2`` where the flow passes (at ``dt=0.05`` it reaches the goal
  in 259 steps). The policy's default ``integrator="flow"`` reaches it at ``dt=0.1`` too.

All have ``max_episode_steps=1000`` and a native batched ``vector_entry_point``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

NAV_ENTRY_POINT = "rantzer_envs.envs.nav.single:RantzerNavEnv"
NAV_VECTOR_ENTRY_POINT = "rantzer_envs.envs.nav.vector:RantzerNavVectorEnv"
NAV_MAX_EPISODE_STEPS = 1000

#: id -> kwargs of the registered navigation variants.
NAV_IDS: dict[str, dict[str, object]] = {
    "RantzerNav-v0": {"version": 0},
    "RantzerNavFig1-v0": {"version": 0, "scene": "paper-fig1", "dt": 0.05},
    "RantzerNav-v1": {"version": 1},
    "RantzerNavFig1-v1": {"version": 1, "scene": "paper-fig1", "dt": 0.05},
}


def register_envs() -> None:
    """Register every id that is not registered yet (calling it twice is harmless)."""
    for env_id, kwargs in NAV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=NAV_ENTRY_POINT,
            vector_entry_point=NAV_VECTOR_ENTRY_POINT,
            max_episode_steps=NAV_MAX_EPISODE_STEPS,
            kwargs=dict(kwargs),
        )
