"""The single env's windows over a large random world (the sensing index and the pymunk world hold only the
obstacles near the robot, rebuilt as it moves) change nothing: the same rollouts as one window over the whole
world, and as windows rebuilt at almost every step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import rantzer_envs  # noqa: F401  (registers the ids)

BIG = {"random_scenes": {"num_obstacles": 2000, "half_size": 50.0}}


def walk(windows: tuple[float, float] | None, steps: int = 3000, seed: int = 11) -> list[tuple]:
    """A random walk with resets; ``windows``: the sides of the sensing index's and the pymunk world's windows
    (None: the env's own)."""
    env = gym.make("RantzerNav-v1", **BIG)
    inner = env.unwrapped
    if windows is not None:
        inner._window_index, inner._window = windows  # type: ignore[attr-defined]
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 2)).astype(np.float32)
    obs, info = env.reset(seed=seed)
    out: list[tuple] = [(obs, info["distance"], info["num_sensed"])]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info["clearance"], info["collision"], info["num_sensed"]))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs, info["distance"]))
    return out


def test_windows_over_a_large_world_give_the_rollouts_of_one_window_over_all_of_it() -> None:
    own = walk(None)
    assert sum(1 for row in own if len(row) == 7 and row[5]) >= 2  # collisions: the swept world was used
    sensing_range = gym.make("RantzerNav-v1", **BIG).unwrapped.sensing_range  # type: ignore[attr-defined]
    # one window over everything; the smallest windows the env allows (twice the sensing range; the pymunk
    # world's reach covers a step of v_max dt = 0.1 from anywhere in it)
    for windows in ((1e4, 1e4), (2.0 * sensing_range, 0.25)):
        other = walk(windows)
        assert len(other) == len(own)
        for x, y in zip(own, other):
            assert len(x) == len(y) and all(np.array_equal(u, v) for u, v in zip(x, y))
