"""BenchMARL trains MAPPO and IPPO on formation_v1 with its own Experiment runner (tiny, CPU, no logger)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import torch
from benchmarl.algorithms import IppoConfig, MappoConfig
from benchmarl.experiment import Callback, Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from tensordict import TensorDictBase

from rantzer_envs.marl.benchmarl_task import CONF_DIR, FormationV1Class, FormationV1Task, load_task_config
from rantzer_envs.marl.torchrl_env import FormationTorchRLEnv


class Record(Callback):
    """Keeps the rewards of every collected batch and the losses of every training step."""

    def __init__(self) -> None:
        super().__init__()
        self.rewards: list[torch.Tensor] = []
        self.losses: list[dict[str, float]] = []
        self.critic_inputs: list[tuple[str, ...]] = []

    def on_batch_collected(self, batch: TensorDictBase) -> None:
        self.rewards.append(batch.get(("next", "agents", "reward")).clone())

    def on_train_end(self, training_td: TensorDictBase, group: str) -> None:
        self.losses.append({k: float(v.mean()) for k, v in training_td.items() if k.startswith("loss")})


def tiny_config(tmp_path: Path, iterations: int) -> ExperimentConfig:
    cfg = ExperimentConfig.get_from_yaml()
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_iters, cfg.max_n_frames = iterations, None
    cfg.on_policy_collected_frames_per_batch = 160
    cfg.on_policy_n_envs_per_worker = 8
    cfg.on_policy_n_minibatch_iters = 1
    cfg.on_policy_minibatch_size = 80
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.create_json = False
    cfg.checkpoint_interval = 0
    cfg.checkpoint_at_end = False
    cfg.save_folder = str(tmp_path)
    return cfg


def small_task(**overrides: Any) -> FormationV1Class:
    task = FormationV1Task.SQUARE.get_from_yaml()
    assert isinstance(task, FormationV1Class)
    task.config.update({"max_cycles": 12, **overrides})
    return task


@pytest.mark.parametrize("algorithm", [MappoConfig, IppoConfig], ids=["mappo", "ippo"])
def test_benchmarl_runs_iterations_with_finite_losses(tmp_path: Path, algorithm: Any) -> None:
    record = Record()
    model = MlpConfig.get_from_yaml()
    model.num_cells = [16, 16]
    experiment = Experiment(
        task=small_task(),
        algorithm_config=algorithm.get_from_yaml(),
        model_config=model,
        critic_model_config=model,
        seed=0,
        config=tiny_config(tmp_path, 2),
        callbacks=[record],
    )
    experiment.run()
    assert experiment.n_iters_performed == 2
    assert experiment.total_frames == 2 * 160
    assert len(record.rewards) == 2 and record.rewards[0].shape == (8, 20, 4, 1)  # (B, T, N, 1)
    assert all(bool(torch.isfinite(r).all()) for r in record.rewards)
    assert len(record.losses) == 2
    for losses in record.losses:
        assert {"loss_objective", "loss_critic"} <= set(losses)
        assert all(math.isfinite(v) for v in losses.values())
    # episodes of 12 steps: the 20 collected steps per copy crossed at least one reset
    assert bool(record.rewards[0].abs().sum() > 0)


def test_mappo_runs_on_the_goal_task(tmp_path: Path) -> None:
    record = Record()
    task = FormationV1Task.GOAL.get_from_yaml()
    task.config.update({"max_cycles": 12})
    model = MlpConfig.get_from_yaml()
    model.num_cells = [16, 16]
    experiment = Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=model,
        critic_model_config=model,
        seed=1,
        config=tiny_config(tmp_path, 1),
        callbacks=[record],
    )
    experiment.run()
    assert experiment.n_iters_performed == 1
    assert record.rewards[0].shape == (8, 20, 6, 1)  # six robots of a new random shape per episode
    assert all(math.isfinite(v) for v in record.losses[0].values())


def test_task_specs_follow_the_env() -> None:
    task = small_task()
    env = task.get_env_fun(num_envs=3, continuous_actions=True, seed=1, device="cpu")()
    assert isinstance(env, FormationTorchRLEnv) and env.batch_size == (3,)
    assert task.group_map(env) == {"agents": ["robot_0", "robot_1", "robot_2", "robot_3"]}
    assert task.max_steps(env) == 12
    obs = task.observation_spec(env)
    assert list(obs.keys(True, True)) == [("agents", "observation")]
    assert obs["agents", "observation"].shape == (4, env.engine.single_observation_space.shape[0])
    assert list(task.info_spec(env).keys(True, True)) == [("agents", "info", "collision")]
    assert task.state_spec(env)["state"].shape == env.engine.state_space.shape
    assert task.action_spec(env)["agents", "action"].shape == (4, 2)
    assert task.supports_continuous_actions() and not task.supports_discrete_actions()
    with pytest.raises(ValueError, match="continuous_actions=False"):
        task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")


def test_every_shipped_task_builds_its_env() -> None:
    files = sorted(p.stem for p in CONF_DIR.glob("*.yaml"))
    assert files == sorted(t.name.lower() for t in FormationV1Task)
    for member in FormationV1Task:
        task = member.get_from_yaml()
        env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
        td = env.reset()
        assert td["agents", "observation"].shape[:2] == (2, env.engine.num_agents)
        assert task.max_steps(env) == load_task_config(CONF_DIR / f"{member.name.lower()}.yaml")["max_cycles"]


def test_a_task_file_must_hold_a_mapping(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("- formation\n- square\n")
    with pytest.raises(ValueError, match="must be a mapping"):
        FormationV1Task.SQUARE.get_from_yaml(str(bad))
    other = tmp_path / "other.yaml"
    other.write_text("formation: triangle\nmax_cycles: 7\n")
    assert FormationV1Task.SQUARE.get_from_yaml(str(other)).config == {"formation": "triangle", "max_cycles": 7}
