"""RantzerNav-v0 is frozen: seeded rollouts replay a stored fixture (flags exact, values to 1e-12).

The fixture ``fixtures/nav_v0_rollouts.npz`` was recorded from the v0 code before the v1 env existed, so the
shipped v0 checkpoints keep seeing the observations, rewards and flags they were trained on. Each scenario
stores its actions (random ones, or the analytic policy's); the replay feeds them back and compares every
observation, reward, flag, numeric info term and robot position. Observations are ``float32`` roundings of
``float64`` quantities, so they are compared to 1e-12 or one ``float32`` spacing, whichever is larger.

Re-record (only when v0 is meant to change, which it is not): ``python tests/envs/test_nav_v0_fixture.py``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import rantzer_envs  # noqa: F401  (registers the ids)
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

pytestmark = pytest.mark.filterwarnings("ignore:.*out of date:DeprecationWarning")

FIXTURE = Path(__file__).with_name("fixtures") / "nav_v0_rollouts.npz"
NAV = "rantzer_envs:RantzerNav-v0"
FIG1 = "rantzer_envs:RantzerNavFig1-v0"
TOL = 1e-12
TERMS = ("progress", "time", "goal", "collision")
FLAGS = ("terminated", "truncated", "is_success", "collision")

#: name -> (env id, make kwargs, seed, steps, policy); policy "random", or the analytic policy's gain.
SINGLE: dict[str, tuple[str, dict[str, Any], int, int, str | float]] = {
    "single_random_s0": (NAV, {"max_episode_steps": 60}, 0, 120, "random"),
    "single_random_s1": (NAV, {}, 1, 100, "random"),
    "single_analytic_s2": (NAV, {}, 2, 150, 1.0),
    "single_analytic_s3": (NAV, {"random_scenes": {"num_obstacles": 5, "robot_radius": 0.2}}, 3, 120, 0.5),
    "single_fig1_analytic": (FIG1, {}, 0, 100, "paper"),
    "single_gap_trap_random": (NAV, {"scene": "gap-trap"}, 4, 80, "random"),
    "single_lidar_s5": (NAV, {"observation_mode": "lidar", "num_rays": 16}, 5, 60, "random"),
    "single_geodesic_s6": (NAV, {"progress_metric": "geodesic"}, 6, 60, "random"),
}
#: name -> (make_vec kwargs, num_envs, seed, steps, policy).
BATCHED: dict[str, tuple[dict[str, Any], int, int, int, str | float]] = {
    "batched_random_s0": ({"max_episode_steps": 40}, 4, 0, 100, "random"),
    "batched_analytic_s10": ({}, 4, 10, 120, 1.0),
}

Act = Callable[[int, np.ndarray, Any], np.ndarray]


def _random_actor(seed: int, shape: tuple[int, ...]) -> Act:
    rng = np.random.default_rng(1000 + seed)

    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        a = rng.uniform(-1.3, 1.3, shape)
        if t % 37 == 5:
            a = a * 1e3  # far outside the box: clipped, then saturated
        return a.astype(np.float32)

    return act


def _analytic_single(gain: str | float) -> Act:
    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        return AnalyticNavPolicy.for_env(env, gain).predict(obs, deterministic=True)[0]

    return act


def _analytic_batched(gain: str | float) -> Act:
    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        return AnalyticNavPolicy.for_vector_env(env, gain).predict(obs, deterministic=True)[0]

    return act


def rollout_single(env: gym.Env, seed: int, steps: int, act: Act) -> dict[str, np.ndarray]:
    """Step ``env`` from ``reset(seed)``, resetting (unseeded) when an episode ends; every output recorded."""
    rec: dict[str, list[Any]] = {}

    def put(key: str, value: Any) -> None:
        rec.setdefault(key, []).append(value)

    def put_reset(obs: np.ndarray, info: dict[str, Any]) -> None:
        put("reset_obs", obs)
        put("reset_distance", info["distance"])
        put("reset_clearance", info["clearance"])
        put("reset_position", env.unwrapped.position)

    obs, info = env.reset(seed=seed)
    put_reset(obs, info)
    for t in range(steps):
        action = np.asarray(act(t, obs, env), dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        put("action", action)
        put("obs", obs)
        put("reward", float(reward))
        put("terminated", terminated)
        put("truncated", truncated)
        put("is_success", info["is_success"])
        put("collision", info["collision"])
        put("distance", info["distance"])
        put("clearance", info["clearance"])
        for name in TERMS:
            put(f"term_{name}", info["reward_terms"][name])
        put("position", env.unwrapped.position)
        if terminated or truncated:
            obs, info = env.reset()
            put_reset(obs, info)
    return {key: np.asarray(values) for key, values in rec.items()}


def rollout_batched(env: gym.vector.VectorEnv, seed: int, steps: int, act: Act) -> dict[str, np.ndarray]:
    """Step a batched env from ``reset(seed)`` (it auto-resets itself); every output recorded."""
    rec: dict[str, list[Any]] = {}
    obs, info = env.reset(seed=seed)
    rec["reset_obs"] = [obs]
    rec["reset_distance"] = [info["distance"]]
    rec["reset_clearance"] = [info["clearance"]]
    for t in range(steps):
        action = np.asarray(act(t, obs, env), dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        values = {
            "action": action,
            "obs": obs,
            "reward": reward,
            "terminated": terminated,
            "truncated": truncated,
            "is_success": info["is_success"],
            "collision": info["collision"],
            "distance": info["distance"],
            "clearance": info["clearance"],
            "position": env.unwrapped.positions,
            **{f"term_{name}": info["reward_terms"][name] for name in TERMS},
        }
        for key, value in values.items():
            rec.setdefault(key, []).append(np.array(value))
    return {key: np.asarray(values) for key, values in rec.items()}


def _replayer(actions: np.ndarray) -> Act:
    return lambda t, obs, env: actions[t]


def record() -> dict[str, np.ndarray]:
    """Every scenario's rollout, flattened to ``"<scenario>/<field>"`` keys."""
    out: dict[str, np.ndarray] = {}
    for name, (env_id, kwargs, seed, steps, policy) in SINGLE.items():
        act = _random_actor(seed, (2,)) if policy == "random" else _analytic_single(policy)
        env = gym.make(env_id, **kwargs)
        for key, value in rollout_single(env, seed, steps, act).items():
            out[f"{name}/{key}"] = value
    for name, (kwargs, num_envs, seed, steps, policy) in BATCHED.items():
        act = _random_actor(seed, (num_envs, 2)) if policy == "random" else _analytic_batched(policy)
        venv = gym.make_vec(NAV, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
        for key, value in rollout_batched(venv, seed, steps, act).items():
            out[f"{name}/{key}"] = value
    return out


@pytest.fixture(scope="module")
def stored() -> dict[str, np.ndarray]:
    with np.load(FIXTURE) as data:
        return {key: data[key] for key in data.files}


def _scenario(stored: dict[str, np.ndarray], name: str) -> dict[str, np.ndarray]:
    prefix = f"{name}/"
    return {key[len(prefix) :]: value for key, value in stored.items() if key.startswith(prefix)}


def assert_same_rollout(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    assert got.keys() == want.keys()
    for key, ref in want.items():
        value = got[key]
        assert value.shape == ref.shape, f"{key}: shape {value.shape} != stored {ref.shape}"
        if key in FLAGS:
            np.testing.assert_array_equal(value, ref, err_msg=key)
        elif ref.dtype == np.float32:
            tol = np.maximum(TOL, np.spacing(np.abs(ref)))
            bad = np.abs(value.astype(np.float64) - ref.astype(np.float64)) > tol
            assert not bad.any(), f"{key}: {int(bad.sum())} entries differ from the fixture beyond float32 rounding"
        else:
            np.testing.assert_allclose(value, ref, rtol=0.0, atol=TOL, err_msg=key)


def test_fixture_is_small_and_covers_every_outcome(stored: dict[str, np.ndarray]) -> None:
    assert FIXTURE.stat().st_size < 200_000
    for flag in FLAGS:
        assert any(stored[f"{name}/{flag}"].any() for name in [*SINGLE, *BATCHED]), f"no rollout has {flag}"


@pytest.mark.parametrize("name", list(SINGLE))
def test_single_v0_replays_the_fixture(stored: dict[str, np.ndarray], name: str) -> None:
    env_id, kwargs, seed, steps, _ = SINGLE[name]
    want = _scenario(stored, name)
    got = rollout_single(gym.make(env_id, **kwargs), seed, steps, _replayer(want["action"]))
    assert_same_rollout(got, want)


@pytest.mark.parametrize("name", list(BATCHED))
def test_batched_v0_replays_the_fixture(stored: dict[str, np.ndarray], name: str) -> None:
    kwargs, num_envs, seed, steps, _ = BATCHED[name]
    want = _scenario(stored, name)
    venv = gym.make_vec(NAV, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    got = rollout_batched(venv, seed, steps, _replayer(want["action"]))
    assert_same_rollout(got, want)


@pytest.mark.parametrize("name", [n for n, spec in SINGLE.items() if spec[4] != "random"])
def test_analytic_policy_on_v0_observations_is_unchanged(stored: dict[str, np.ndarray], name: str) -> None:
    """The analytic policy recomputes the stored actions from the v0 rollout it drove."""
    env_id, kwargs, seed, steps, gain = SINGLE[name]
    want = _scenario(stored, name)
    policy = _analytic_single(gain)
    actions: list[np.ndarray] = []

    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        actions.append(policy(t, obs, env))
        return want["action"][t]

    rollout_single(gym.make(env_id, **kwargs), seed, steps, act)
    np.testing.assert_allclose(np.asarray(actions, dtype=np.float64), want["action"], rtol=0.0, atol=1e-9)


if __name__ == "__main__":
    FIXTURE.parent.mkdir(exist_ok=True)
    np.savez_compressed(FIXTURE, **record())
    print(f"wrote {FIXTURE} ({FIXTURE.stat().st_size:,} bytes)", file=sys.stderr)
