"""formation_v0 is frozen: seeded rollouts replay a stored fixture (flags exact, values to 1e-12).

The fixture ``fixtures/formation_v0_rollouts.npz`` was recorded from the v0 code before formation_v1 existed, so
the shipped ``ppo-formation-square`` checkpoint keeps seeing the observations, rewards and flags it was trained
on. Each scenario stores its actions (random ones, some far outside the box, or the analytic controller (8)'s);
the replay feeds them back and compares every observation, reward (agent and team), reward term, flag, robot
position and ``state()``. The scenarios cover the presets with a start and random starts, both reward modes,
the small-``N`` (all pairs) and the large-``N`` (spatial index) broad phases, and robot-robot contacts.

Re-record (only when v0 is meant to change, which it is not): ``python tests/envs/test_formation_v0_fixture.py``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rantzer_envs import formation_v0
from rantzer_envs.envs.formation import env as formation_env
from rantzer_envs.envs.formation import physics as formation_physics
from rantzer_envs.envs.formation.physics import BRUTE_FORCE_MAX
from rantzer_envs.policies.analytic_formation import AnalyticFormationPolicy

FIXTURE = Path(__file__).with_name("fixtures") / "formation_v0_rollouts.npz"
TOL = 1e-12
TERMS = ("formation", "collision", "success")
FLAGS = ("terminated", "truncated", "is_success", "collision", "agent_collided")

#: name -> (parallel_env kwargs, seed, steps, policy, reset options); policy "random" or "analytic".
SCENARIOS: dict[str, tuple[dict[str, Any], int, int, str, dict[str, Any] | None]] = {
    "fig2_preset_analytic": ({"formation": "paper-fig2", "max_cycles": 100}, 0, 120, "analytic", None),
    "fig2_wide_random_team": ({"formation": "paper-fig2-wide", "reward": "team"}, 1, 60, "random", None),
    "square_random_start_analytic": ({"formation": "square", "max_cycles": 90}, 2, 120, "analytic", None),
    "square_near_shape_analytic": ({"formation": "square", "reward": "team"}, 9, 60, "analytic", {"crowd": 1.03}),
    "hexagon_random_team": ({"formation": "hexagon", "reward": "team", "max_cycles": 40}, 3, 90, "random", None),
    "triangle_forced_start_random": ({"formation": "triangle", "start": "random"}, 4, 60, "random", None),
    "random_shape_analytic": ({"formation": "random", "num_robots": 8, "formation_seed": 5}, 5, 80, "analytic", None),
    "grid30_random": ({"formation": "grid", "num_robots": 30, "max_cycles": 30}, 6, 45, "random", None),
    "random30_crowded_analytic": ({"formation": "random", "num_robots": 30}, 7, 25, "analytic", {"crowd": 0.45}),
    "line_contact": ({"formation": "line", "num_robots": 5}, 8, 40, "squeeze", {"crowd": 0.3}),
    "grid30_contact": ({"formation": "grid", "num_robots": 30}, 10, 14, "squeeze", {"crowd": 0.35}),
}

Act = Callable[[int, np.ndarray, Any], np.ndarray]


def _random_actor(seed: int) -> Act:
    rng = np.random.default_rng(2000 + seed)

    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        a = rng.uniform(-1.3, 1.3, (len(env.possible_agents), 2))
        if t % 29 == 3:
            a = a * 1e3  # far outside the box: clipped, then saturated
        return a.astype(np.float32)

    return act


def _analytic_actor() -> Act:
    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        return np.asarray(AnalyticFormationPolicy.from_env(env).predict(obs)[0], dtype=np.float32)

    return act


def _squeeze_actor() -> Act:
    """Every robot at full speed towards the team's centroid: robot-robot contacts."""

    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        d = env.q.mean(axis=0) - env.q
        return (d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)).astype(np.float32)

    return act


def _actor(policy: str, seed: int) -> Act:
    return {"random": lambda: _random_actor(seed), "analytic": _analytic_actor, "squeeze": _squeeze_actor}[policy]()


def _options(env: Any, extra: dict[str, Any] | None) -> dict[str, Any] | None:
    if extra is None:
        return None
    return {"start": extra["crowd"] * env.config.spec.desired}  # the shape shrunk: robots sense each other


def rollout(env: Any, seed: int, steps: int, act: Act, extra: dict[str, Any] | None) -> dict[str, np.ndarray]:
    """Step ``env`` from ``reset(seed)``, resetting (unseeded) when an episode ends; every output recorded."""
    agents = env.possible_agents
    rec: dict[str, list[Any]] = {}

    def put(key: str, value: Any) -> None:
        rec.setdefault(key, []).append(value)

    def put_reset(obs: dict[str, np.ndarray], infos: dict[str, Any]) -> np.ndarray:
        stacked = np.stack([obs[a] for a in agents])
        put("reset_obs", stacked)
        put("reset_position", env.q.copy())
        put("reset_state", env.state())
        put("reset_is_success", [infos[a]["is_success"] for a in agents])
        return stacked

    obs = put_reset(*env.reset(seed=seed, options=_options(env, extra)))
    for t in range(steps):
        action = np.asarray(act(t, obs, env), dtype=np.float32)
        out, rewards, terms, truncs, infos = env.step({a: action[k] for k, a in enumerate(agents)})
        obs = np.stack([out[a] for a in agents])
        put("action", action)
        put("obs", obs)
        put("reward", [rewards[a] for a in agents])
        put("terminated", [terms[a] for a in agents])
        put("truncated", [truncs[a] for a in agents])
        for flag in ("is_success", "collision", "agent_collided"):
            put(flag, [infos[a][flag] for a in agents])
        for name in TERMS:
            put(f"term_{name}", [infos[a]["reward_terms"][name] for a in agents])
        put("position", env.q.copy())
        put("state", env.state())
        put("edge_errors", env.edge_errors())
        if not env.agents:
            obs = put_reset(*env.reset(options=_options(env, extra)))
    return {key: np.asarray(values) for key, values in rec.items()}


def _replayer(actions: np.ndarray) -> Act:
    return lambda t, obs, env: actions[t]


def record() -> dict[str, np.ndarray]:
    """Every scenario's rollout, flattened to ``"<scenario>/<field>"`` keys."""
    out: dict[str, np.ndarray] = {}
    for name, (kwargs, seed, steps, policy, extra) in SCENARIOS.items():
        env = formation_v0.parallel_env(**kwargs)
        for key, value in rollout(env, seed, steps, _actor(policy, seed), extra).items():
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
        if key in FLAGS or ref.dtype == np.bool_:
            np.testing.assert_array_equal(value, ref, err_msg=key)
        elif ref.dtype == np.float32:
            tol = np.maximum(TOL, np.spacing(np.abs(ref)))
            bad = np.abs(value.astype(np.float64) - ref.astype(np.float64)) > tol
            assert not bad.any(), f"{key}: {int(bad.sum())} entries differ from the fixture beyond float32 rounding"
        else:
            np.testing.assert_allclose(value, ref, rtol=0.0, atol=TOL, err_msg=key)


def test_fixture_is_small_and_covers_every_outcome(stored: dict[str, np.ndarray]) -> None:
    assert FIXTURE.stat().st_size < 500_000
    for flag in ("terminated", "truncated", "is_success", "collision"):
        assert any(stored[f"{name}/{flag}"].any() for name in SCENARIOS), f"no rollout has {flag}"
    # agent rewards differ between agents somewhere; team rewards never do
    assert any(np.ptp(stored[f"{n}/reward"], axis=1).max() > 0 for n, s in SCENARIOS.items() if "reward" not in s[0])
    for name, (kwargs, *_rest) in SCENARIOS.items():
        if kwargs.get("reward") == "team":
            assert np.ptp(stored[f"{name}/reward"], axis=1).max() == 0.0


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_formation_v0_replays_the_fixture(stored: dict[str, np.ndarray], name: str) -> None:
    kwargs, seed, steps, _, extra = SCENARIOS[name]
    want = _scenario(stored, name)
    got = rollout(formation_v0.parallel_env(**kwargs), seed, steps, _replayer(want["action"]), extra)
    assert_same_rollout(got, want)


@pytest.mark.parametrize(
    "name", [n for n, spec in SCENARIOS.items() if spec[0].get("num_robots", 0) <= BRUTE_FORCE_MAX]
)
def test_the_grid_broad_phase_replays_the_small_teams(
    stored: dict[str, np.ndarray], name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Small teams test all pairs (faster); the world's grid (``close_pairs``) gives the same rollout bit for bit."""
    monkeypatch.setattr(formation_env, "BRUTE_FORCE_MAX", 0)
    monkeypatch.setattr(formation_physics, "BRUTE_FORCE_MAX", 0)
    kwargs, seed, steps, _, extra = SCENARIOS[name]
    want = _scenario(stored, name)
    env = formation_v0.parallel_env(**kwargs)
    assert env._brute is None
    got = rollout(env, seed, steps, _replayer(want["action"]), extra)
    assert got.keys() == want.keys()
    for key, ref in want.items():
        np.testing.assert_array_equal(got[key], ref, err_msg=key)


@pytest.mark.parametrize("name", [n for n, spec in SCENARIOS.items() if spec[3] == "analytic"])
def test_analytic_policy_on_v0_observations_is_unchanged(stored: dict[str, np.ndarray], name: str) -> None:
    """The analytic controller recomputes the stored actions from the v0 rollout it drove."""
    kwargs, seed, steps, _, extra = SCENARIOS[name]
    want = _scenario(stored, name)
    policy = _analytic_actor()
    actions: list[np.ndarray] = []

    def act(t: int, obs: np.ndarray, env: Any) -> np.ndarray:
        actions.append(policy(t, obs, env))
        return want["action"][t]

    rollout(formation_v0.parallel_env(**kwargs), seed, steps, act, extra)
    np.testing.assert_allclose(np.asarray(actions, dtype=np.float64), want["action"], rtol=0.0, atol=1e-6)


if __name__ == "__main__":
    FIXTURE.parent.mkdir(exist_ok=True)
    np.savez_compressed(FIXTURE, **record())
    print(f"wrote {FIXTURE} ({FIXTURE.stat().st_size:,} bytes)", file=sys.stderr)
