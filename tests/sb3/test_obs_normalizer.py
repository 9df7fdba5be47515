"""Baked observation normalisation: the reloaded zip on raw obs acts as the model inside VecNormalize."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from rantzer_envs.sb3.obs_normalizer import NormalizedFlatten, bake_obs_normalization


def _venv() -> VecNormalize:
    return VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(2)]), clip_obs=3.0)


@pytest.mark.parametrize("algo", [PPO, SAC])
def test_baked_model_matches_vecnormalize(tmp_path: Path, algo: type) -> None:
    venv = _venv()
    venv.seed(0)
    ppo_kw = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    kw = ppo_kw if algo is PPO else {"learning_starts": 50, "batch_size": 32}
    model = algo("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [16]}, **kw)
    model.learn(256)
    venv.training = False
    rng = np.random.default_rng(0)
    raw = rng.uniform(-8, 8, size=(50, 3)).astype(np.float32)  # far out: exercises the clip
    expected, _ = model.predict(venv.normalize_obs(raw), deterministic=True)
    baked = bake_obs_normalization(model, venv)
    assert baked["clip_obs"] == 3.0 and len(baked["mean"]) == 3
    model.save(tmp_path / "m.zip")
    loaded = algo.load(tmp_path / "m.zip", device="cpu")
    assert any(isinstance(m, NormalizedFlatten) for m in loaded.policy.modules())
    got, _ = loaded.predict(raw, deterministic=True)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="only FlattenExtractor"):
        bake_obs_normalization(loaded, venv)


def test_invalid_statistics() -> None:
    space = gym.spaces.Box(-1, 1, (2,))
    with pytest.raises(ValueError, match="must have 2 entries"):
        NormalizedFlatten(space, [0.0], [1.0, 1.0], 10.0, 1e-8)
    with pytest.raises(ValueError, match="var"):
        NormalizedFlatten(space, [0.0, 0.0], [-1.0, 1.0], 10.0, 1e-8)
    with pytest.raises(ValueError, match="clip_obs=0"):
        NormalizedFlatten(space, [0.0, 0.0], [1.0, 1.0], 0, 1e-8)
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_obs=False)
    with pytest.raises(ValueError, match="norm_obs=False"):
        bake_obs_normalization(PPO("MlpPolicy", venv, device="cpu"), venv)
