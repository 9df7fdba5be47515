"""The analytic navigation policies never collide: the regression cases and a property over the scene samplers.

``phi`` has no walls: where an obstacle near a wall deflects the flow of ``-grad phi`` outwards (a goal and a
start near one wall), its integral curve leaves the arena. The ``"flow"`` integrator projects the sampled
flow onto the arena observed in the ``RantzerNav-v1`` wall rows, so the robot slides along a wall (or stops
at it) instead of hitting it. The ``"euler"`` integrator is the documented comparison mode that overshoots
into obstacles in narrow gaps (``AnalyticNavPolicy``): it is not part of the property.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rantzer_envs  # noqa: F401  (registers the ids)
from rantzer_envs.bench.suites import forest_goal, forest_start
from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.seeding import evaluation_seed

#: The auditor's safe gain of the forest with the goal of ``rantzer bench --suite forest --seed 7000000``
#: episodes 15-19 (``rantzer_envs.audit.safe_gain``, about a minute of CPU; the bench caches it in
#: ``OUT/safe_gains.json``), times the ``"safe"`` margin 1.1. An input of the regression case, not a result.
FOREST_7000000_SAFE_GAIN = 1.1 * 1.3267188919106057


def _episode(env: Any, policy: AnalyticNavPolicy, max_steps: int, obs: np.ndarray) -> tuple[str, float, int]:
    """Run one single-env episode: ``(outcome, smallest clearance, steps)``."""
    smallest = np.inf
    for step in range(1, max_steps + 1):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        smallest = min(smallest, float(info["clearance"]))
        if info["collision"]:
            return "collision", smallest, step
        if terminated or truncated:
            return ("success" if info["is_success"] else "timeout"), smallest, step
    return "running", smallest, max_steps


def _forest_episode_18() -> NavScene:
    """Episode 18 of ``rantzer bench --suite forest --seed 7000000`` (reset seed 8000018; its group's goal is
    drawn from the reset seed of episode 15)."""
    base = nav_scene("forest")
    goal = forest_goal(evaluation_seed(7_000_000, 15))
    scene = NavScene(
        goal=goal,
        repulsion=base.repulsion,
        obstacles=base.obstacles,
        robot_radius=base.robot_radius,
        arena=base.arena,
        name="forest",
    )
    return scene.with_start(forest_start(evaluation_seed(7_000_000, 18), goal))


@pytest.mark.parametrize("gain", ["paper", "safe"])
def test_forest_seed_7000000_episode_18_passes_between_an_obstacle_and_the_wall(gain: str) -> None:
    """Both analytic policies hit the wall ``x = 40`` at step 131: the flow rounds the disc at ``(39.52, -20.34)``
    (radius 0.47, 0.004 from the wall) on the wall's side."""
    scene = _forest_episode_18()
    env = RantzerNavEnv(scene=scene, version=1)
    obs, _ = env.reset(seed=evaluation_seed(7_000_000, 18))
    if gain == "paper":
        policy = AnalyticNavPolicy.for_env(env, "paper")
    else:
        policy = AnalyticNavPolicy.for_env(env, FOREST_7000000_SAFE_GAIN, speed="rescaled")
    outcome, smallest, steps = _episode(env, policy, 400, obs)
    assert outcome != "collision", (outcome, steps)
    assert steps > 131 and 0.0 < smallest < 0.01  # it went through the gap by the wall, off it


@pytest.mark.parametrize(
    ("seed", "speed", "want"),
    [
        (evaluation_seed(0, 151), "rescaled", "stall"),  # rantzer bench --suite random --seed 0, episode 151
        (217, "rescaled", "success"),  # training seeds
        (390, "rescaled", "success"),
        (217, "gradient", "timeout"),  # the safe gain crawls along the same curve
        (390, "gradient", "timeout"),
    ],
)
def test_safe_gain_near_a_wall_does_not_collide(seed: int, speed: str, want: str) -> None:
    """``analytic:safe`` on random scenes whose goal and start lie near one wall (the episodes of those seeds
    as first drawn, given to the env): the flow bends out of the arena round an obstacle. Confined to the
    arena it reaches the goal along the wall, or (episode 151) stops at the wall where ``-grad phi`` points out
    of it (a stall, not a collision)."""
    # the episode of the reported runs: the former sampler's draw for the seed, which RantzerNav-v0 keeps
    drawn = RantzerNavEnv(version=0)
    drawn.reset(seed=seed)
    env = gym.make("RantzerNav-v1", max_episode_steps=400)
    obs, _ = env.reset(seed=seed, options={"scene": drawn.scene})
    policy = AnalyticNavPolicy.for_env(env, "safe", speed=speed)  # type: ignore[arg-type]
    outcome, smallest, steps = _episode(env, policy, 400, obs)
    assert outcome != "collision" and smallest > 0.0, (outcome, steps)
    if want == "stall":
        assert outcome == "timeout"
        q = env.unwrapped.position
        (x0, y0), (x1, y1) = env.unwrapped.scene.arena
        assert 0.0 < min(q[0] - x0, x1 - q[0], q[1] - y0, y1 - q[1]) < 1e-5  # at rest by the wall, off it
        assert np.linalg.norm(q - np.asarray(env.unwrapped.scene.goal)) > 1.0
    else:
        assert outcome == want


#: Scene samplers of the property: the env's random scenes (default, dense, a 10^3-obstacle map, a disc
#: robot) and the forest preset with random starts.
WORLDS: dict[str, dict[str, Any]] = {
    "random": {},
    "dense": {"random_scenes": {"num_obstacles": 16, "narrow_gap_prob": 0.6}},
    "robot": {"random_scenes": {"num_obstacles": 10, "robot_radius": 0.2}},
    "thousand": {"random_scenes": {"num_obstacles": 1000, "half_size": 40.0}},
    "forest": {"scene": "forest"},
}
#: Worlds small enough for the scene-dependent gains (``M m1`` costs 0.6 ms per distinct radius, the
#: auditor's safe gain about half a second per 8-obstacle scene).
SMALL = ("random", "dense", "robot")
ROWS = 4
STEPS = 300


@settings(max_examples=20, deadline=None)
@given(
    world=st.sampled_from(sorted(WORLDS)),
    gain=st.one_of(st.sampled_from(["paper", "safe"]), st.floats(1e-3, 1e2).map(lambda k: round(k, 6))),
    speed=st.sampled_from(["gradient", "rescaled"]),
    seed=st.integers(0, 999_999),
)
@pytest.mark.slow
def test_analytic_flow_policies_never_collide(world: str, gain: str | float, speed: str, seed: int) -> None:
    """``ROWS`` episodes of ``STEPS`` steps of the analytic policy at any gain (the paper's, the safe one, a
    fixed ``k_a`` from 1e-3 to 1e2) and either speed on any scene the samplers draw: no collision."""
    if isinstance(gain, str) and world not in SMALL:
        gain = 1.0
    kwargs = dict(WORLDS[world])
    scene = kwargs.pop("scene", None)
    if scene is not None:
        kwargs["scene"] = nav_scene(scene).with_start(None)
    env = RantzerNavVectorEnv(num_envs=ROWS, version=1, max_episode_steps=STEPS, **kwargs)
    obs, _ = env.reset(seed=seed)
    policy = AnalyticNavPolicy.for_vector_env(env, gain, speed=speed)  # type: ignore[arg-type]
    live = np.ones(ROWS, dtype=bool)  # rows still in their first episode (a finished row auto-resets)
    for _ in range(STEPS):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert not np.any(info["collision"] & live), (world, gain, speed, seed)
        assert np.all(info["clearance"][live] > 0.0)
        live &= ~(terminated | truncated)
        if not live.any():
            break
