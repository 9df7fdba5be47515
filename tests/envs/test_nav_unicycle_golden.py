"""Seeded rollouts of RantzerNav-v1's robots, bit for bit: the digests of the observations, rewards, flags,
positions and headings of the single env and the batched env (numpy and numba kernels) are those recorded when
the unicycle's step was last rewritten for speed, so a faster step cannot change a result."""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np
import pytest

from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.scenes.presets import FIG1_REPULSION

ROBOTS: dict[str, dict[str, Any]] = {
    "holonomic": {},
    "unicycle": {"kinematics": "unicycle"},
    "diff_drive": {"kinematics": "diff_drive", "wheel_base": 0.4},
    "limited": {"kinematics": "unicycle", "forward_only": True, "accel_max": 3.0, "alpha_max": 5.0, "omega_max": 2.0},
    "fast_turn": {"kinematics": "unicycle", "omega_max": 20.0},  # steps turning by more than pi / 2
}
#: Obstacles in the way, a fixed scene with random starts (no start).
FIELD = NavScene(
    goal=(4.0, 0.0),
    repulsion=FIG1_REPULSION,
    obstacles=tuple(Obstacle(center=(x, y), radius=0.45) for x in (-2.0, 0.0, 2.0) for y in (-2.0, 0.0, 2.0)),
    arena=((-5.0, -5.0), (5.0, 5.0)),
)
SCENES = {"random": None, "fixed": FIELD}
STEPS = 150
ROWS = 8

#: sha256 (first 16 hex digits) of each rollout, recorded on the step before it was made faster (this
#: machine's libm: a platform whose sin, cos or atan round differently records its own). The robots with a
#: heading re-recorded once, when the arc took the angle-addition formulas (kinematics.unicycle_motion_trig:
#: a change at the rounding level, every flag of 400-step rollouts the same, every value within 3e-14).
SINGLE = {
    ("holonomic", "random"): "18a24ba03b6d5bfa",
    ("holonomic", "fixed"): "d92403b8125e2059",
    ("unicycle", "random"): "6725b55d954c4105",
    ("unicycle", "fixed"): "ecc22dc1e4e69299",
    ("diff_drive", "random"): "97c226c02d4b789a",
    ("diff_drive", "fixed"): "34d0564fb47b5e19",
    ("limited", "random"): "2c3f6dc0cb819c67",
    ("limited", "fixed"): "28f987da5cd700cb",
    ("fast_turn", "random"): "97ae12697129ffbd",
    ("fast_turn", "fixed"): "76748e81b89966b6",
}
#: The batched env's, numpy and numba kernels alike.
BATCHED = {
    ("holonomic", "random"): "e1bb296994894859",
    ("holonomic", "fixed"): "543bfbe4bc0ea41b",
    ("unicycle", "random"): "3957cd41c1edef5a",
    ("unicycle", "fixed"): "d7712c463bcaef60",
    ("diff_drive", "random"): "e862ac40581cfb87",
    ("diff_drive", "fixed"): "63bb9b8d60cb4d48",
    ("limited", "random"): "7a7c28e447472c5e",
    ("limited", "fixed"): "364179171c01f827",
    ("fast_turn", "random"): "332be15d40002cc7",
    ("fast_turn", "fixed"): "442999cc5199a2d3",
}


def actions(rng: np.random.Generator, rows: int) -> np.ndarray:
    """Random commands, full speed ahead half of the time (contacts with obstacles and walls), beyond the box."""
    a = rng.uniform(-1.3, 1.3, (rows, 2))
    a[rng.uniform(size=rows) < 0.5, 0] = 1.0
    return a.astype(np.float32)


def _feed(h: Any, *arrays: Any) -> None:
    for x in arrays:
        h.update(np.ascontiguousarray(x).tobytes())


def single_digest(robot: dict[str, Any], scene: NavScene | None) -> str:
    env = RantzerNavEnv(scene=scene, **robot)
    h = hashlib.sha256()
    obs, _ = env.reset(seed=3)
    _feed(h, obs)
    rng = np.random.default_rng(7)
    for _ in range(STEPS):
        obs, reward, term, trunc, info = env.step(actions(rng, 1)[0])
        _feed(h, obs, np.float64(reward), np.bool_(term), np.bool_(trunc), env.position, np.float64(env.heading))
        _feed(h, np.bool_(info["collision"]), np.float64(info["clearance"]))
        if term or trunc:
            obs, _ = env.reset()
            _feed(h, obs)
    return h.hexdigest()[:16]


def batched_digest(robot: dict[str, Any], scene: NavScene | None, kernels: str) -> str:
    env = RantzerNavVectorEnv(ROWS, scene=scene, max_episode_steps=40, kernels=kernels, **robot)
    assert env.kernels == kernels
    h = hashlib.sha256()
    obs, _ = env.reset(seed=3)
    _feed(h, obs)
    rng = np.random.default_rng(7)
    for _ in range(STEPS):
        obs, reward, term, trunc, info = env.step(actions(rng, ROWS))
        _feed(h, obs, reward, term, trunc, env.positions, env.headings, info["collision"], info["clearance"])
    return h.hexdigest()[:16]


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("robot", ROBOTS)
def test_single_env_rollout_is_unchanged(robot: str, scene: str) -> None:
    assert single_digest(ROBOTS[robot], SCENES[scene]) == SINGLE[robot, scene]


@pytest.mark.parametrize("kernels", ["numpy", "numba"])
@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("robot", ROBOTS)
def test_batched_env_rollout_is_unchanged(robot: str, scene: str, kernels: str) -> None:
    assert batched_digest(ROBOTS[robot], SCENES[scene], kernels) == BATCHED[robot, scene]
