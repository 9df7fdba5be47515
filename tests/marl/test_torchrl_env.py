"""The batched formation_v1 as a TorchRL EnvBase: specs, VMAS-style keys, seeding, partial resets."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs, step_mdp

from rantzer_envs import formation_v1
from rantzer_envs.marl.torchrl_env import FormationTorchRLEnv

KW = {"formation": "square", "obstacles": 4, "max_cycles": 10}


def test_check_env_specs_and_the_keys_of_a_rollout() -> None:
    env = FormationTorchRLEnv(num_envs=4, seed=0, **KW)
    check_env_specs(env)
    d = env.engine.single_observation_space.shape[0]
    td = env.rollout(25, break_when_any_done=False)
    assert td.batch_size == (4, 25)
    assert td["agents", "observation"].shape == (4, 25, 4, d)
    assert td["agents", "action"].shape == (4, 25, 4, 2)
    assert td["next", "agents", "reward"].shape == (4, 25, 4, 1)
    assert td["next", "agents", "info", "collision"].dtype == torch.bool
    assert td["next", "state"].shape == (4, 25, env.engine.state_space.shape[0])
    for key in ("done", "terminated", "truncated"):
        assert td["next", key].shape == (4, 25, 1)
    # max_cycles=10: every copy is truncated at its 10th and 20th step and reset by TorchRL
    truncated = td["next", "truncated"][..., 0]
    assert truncated[:, 9].all() and truncated[:, 19].all() and int(truncated.sum()) == 8
    assert torch.equal(td["next", "done"], td["next", "terminated"] | td["next", "truncated"])
    assert env.group_map == {"agents": ["robot_0", "robot_1", "robot_2", "robot_3"]}


def test_row_b_plays_the_parallel_env_episode_of_seed_plus_b() -> None:
    env = FormationTorchRLEnv(num_envs=3, seed=7, **KW)
    td = env.reset()
    for b in range(3):
        pz = formation_v1.parallel_env(**KW)
        obs, _ = pz.reset(seed=7 + b)
        expected = np.stack([obs[a] for a in pz.possible_agents])
        assert np.array_equal(td["agents", "observation"][b].numpy(), expected)
    again = FormationTorchRLEnv(num_envs=3, **KW)
    again.set_seed(7)
    assert torch.equal(again.reset()["agents", "observation"], td["agents", "observation"])
    actions = torch.rand(3, 4, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
    out = env.step(td.set(("agents", "action"), actions))
    pz = formation_v1.parallel_env(**KW)
    pz.reset(seed=8)
    obs, rew, *_ = pz.step({a: actions[1, i].numpy() for i, a in enumerate(pz.possible_agents)})
    assert np.array_equal(out["next", "agents", "observation"][1].numpy(), np.stack(list(obs.values())))
    assert np.allclose(out["next", "agents", "reward"][1, :, 0].numpy(), list(rew.values()), rtol=0, atol=1e-6)


def test_partial_reset_resets_only_the_masked_rows() -> None:
    env = FormationTorchRLEnv(num_envs=4, seed=3, **KW)
    td = env.rand_step(env.reset())
    positions = env.engine.positions
    nxt = step_mdp(td)
    before = nxt["agents", "observation"].clone()
    nxt["_reset"] = torch.tensor([[True], [False], [True], [False]])
    out = env.reset(nxt)
    after = out["agents", "observation"]
    now = env.engine.positions
    assert np.array_equal(now[[1, 3]], positions[[1, 3]]) and torch.equal(after[[1, 3]], before[[1, 3]])
    assert not np.array_equal(now[0], positions[0]) and not np.array_equal(now[2], positions[2])
    assert torch.equal(after, torch.from_numpy(env.engine.reset_rows(np.zeros(4, dtype=bool))))
    assert not out["done"].any()


def test_bad_arguments_name_the_field() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        FormationTorchRLEnv(num_envs=0, **KW)
    with pytest.raises(ValueError, match="unknown keyword"):
        FormationTorchRLEnv(num_envs=1, colour="red")
    env = FormationTorchRLEnv(num_envs=2, seed=0, **KW)
    td = env.reset()
    td["agents", "action"] = torch.full((2, 4, 2), float("nan"))
    with pytest.raises(ValueError, match="actions"):
        env.step(td)


def test_the_marl_modules_do_not_import_torchvision() -> None:
    # torchvision from PyPI does not import beside the CPU torch build; nothing here may need it
    code = (
        "import sys\n"
        "import rantzer_envs.marl.benchmarl_task, rantzer_envs.marl.torchrl_env\n"
        "import benchmarl.experiment, benchmarl.algorithms\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'torchvision'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip() == "[]"
