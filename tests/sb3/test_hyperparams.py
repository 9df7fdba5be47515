"""Hyperparameter files: the shipped ones parse; typing, unknown keys and schedules are enforced."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch.nn as nn

from rantzer_envs.sb3.hyperparams import (
    load_hyperparams,
    parse_block,
    resolve_learning_rate,
    torch_policy_kwargs,
)

FILES = Path(__file__).resolve().parents[2] / "baselines" / "hyperparams"


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
@pytest.mark.parametrize("env_id", ["RantzerNav-v1", "RantzerNav-v0", "formation:square"])
def test_shipped_files_parse(algo: str, env_id: str) -> None:
    hp = load_hyperparams(FILES / f"{algo}.yml", env_id, algo)
    assert hp.env_id == env_id and hp.algo == algo
    assert hp.n_timesteps >= 10_000 and hp.n_envs >= 1
    assert set(hp.algo_kwargs).isdisjoint({"n_timesteps", "n_envs", "policy", "normalize", "env_kwargs"})


def test_types_are_checked_not_evaluated() -> None:
    with pytest.raises(ValueError, match=r"learning_rate='3e-4'.*write 3.0e-4"):
        parse_block("X", "ppo", {"learning_rate": "3e-4"})
    with pytest.raises(ValueError, match=r"n_steps=.*__import__.*must be of type int$"):
        parse_block("X", "ppo", {"n_steps": "__import__('os')"})
    with pytest.raises(ValueError, match=r"gamma='0.99'.*write 3.0e-4"):
        parse_block("X", "ppo", {"gamma": "0.99"})
    with pytest.raises(ValueError, match=r"n_envs=True"):
        parse_block("X", "ppo", {"n_envs": True})
    with pytest.raises(ValueError, match=r"n_timesteps=0: must be >= 1"):
        parse_block("X", "ppo", {"n_timesteps": 0})
    assert parse_block("X", "ppo", {"gamma": 1}).algo_kwargs["gamma"] == 1  # ints are valid floats


def test_unknown_keys_are_errors() -> None:
    with pytest.raises(ValueError, match=r"X: unknown key\(s\) \['n_stpes'\]"):
        parse_block("X", "ppo", {"n_stpes": 64})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['n_steps'\]"):
        parse_block("X", "sac", {"n_steps": 64})  # a PPO key is not a SAC key
    with pytest.raises(ValueError, match=r"X.normalize: unknown key\(s\) \['norm_obz'\]"):
        parse_block("X", "ppo", {"normalize": {"norm_obz": True}})
    with pytest.raises(ValueError, match=r"X.policy_kwargs: unknown key"):
        parse_block("X", "ppo", {"policy_kwargs": {"layers": [64]}})
    with pytest.raises(ValueError, match=r"activation_fn='sigmoid'"):
        parse_block("X", "ppo", {"policy_kwargs": {"activation_fn": "sigmoid"}})
    with pytest.raises(ValueError, match=r"vec_env='ray'"):
        parse_block("X", "ppo", {"vec_env": "ray"})
    with pytest.raises(ValueError, match=r"algo='a2c'"):
        parse_block("X", "a2c", {})


def test_missing_block_and_bad_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"env='Nope-v0': no block"):
        load_hyperparams(FILES / "ppo.yml", "Nope-v0", "ppo")
    bad = tmp_path / "bad.yml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="must be a mapping"):
        load_hyperparams(bad, "X", "ppo")


def test_schedules_and_policy_kwargs() -> None:
    sched = resolve_learning_rate("lin_1.0e-3")
    assert callable(sched) and sched(1.0) == pytest.approx(1e-3) and sched(0.25) == pytest.approx(2.5e-4)
    assert resolve_learning_rate(3.0e-4) == pytest.approx(3e-4)
    with pytest.raises(ValueError, match="lin_<float>"):
        parse_block("X", "ppo", {"learning_rate": "cosine"})
    kw = torch_policy_kwargs({"net_arch": [8], "activation_fn": "relu"})
    assert kw == {"net_arch": [8], "activation_fn": nn.ReLU}
    assert parse_block("X", "ppo", {"normalize": True}).normalize == {}
    assert parse_block("X", "ppo", {}).normalize is None


def test_shipped_scratch_file_parses() -> None:
    hp = load_hyperparams(FILES / "ppo-scratch.yml", "RantzerNav-v0", "ppo")
    assert hp.policy == "GoalFramePolicy" and hp.pretrain is None
    assert hp.env_kwargs == {"progress_metric": "geodesic"}
    shipped = load_hyperparams(FILES / "ppo.yml", "RantzerNav-v0", "ppo")
    assert shipped.pretrain is not None and shipped.pretrain["teacher"] == "analytic:paper"


@pytest.mark.parametrize(
    ("body", "algo", "match"),
    [
        ("policy: GoalFramePolicy", "sac", r"RantzerNav-v0.policy='GoalFramePolicy': .*ppo only"),
        (
            "policy_kwargs: {mirror: true}",
            "ppo",
            r"policy_kwargs.mirror: is an option of GoalFramePolicy, RobotFramePolicy, OffsetFramePolicy and "
            r"RecurrentOffsetFramePolicy only",
        ),
        ("policy: CnnPolicy", "ppo", r"policy='CnnPolicy': must be one of"),
        ("normalize: true\n  pretrain: {iterations: 2}", "ppo", r"pretrain: needs a policy on raw observations"),
        ("pretrain: {steps: -3}", "ppo", r"RantzerNav-v0.pretrain.steps=-3: must be an integer >= 1"),
        ("pretrain: {steps: 3}", "sac", r"RantzerNav-v0.pretrain: the DAgger warm start is for algo ppo only"),
        ("log_std_floor: -2.0", "sac", r"RantzerNav-v0: unknown key\(s\) \['log_std_floor'\]"),
        ("log_std_floor: '-2'", "ppo", r"RantzerNav-v0.log_std_floor='-2': must be of type float/int"),
        ("log_std_floor: .nan", "ppo", r"RantzerNav-v0.log_std_floor=nan: must be a finite number"),
        (
            "log_std_floor: -1.0\n  policy_kwargs: {log_std_init: -1.5}",
            "ppo",
            r"RantzerNav-v0.log_std_floor=-1.0: must be <= policy_kwargs.log_std_init=-1.5",
        ),
    ],
)
def test_bad_blocks_name_the_key(tmp_path: Path, body: str, algo: str, match: str) -> None:
    f = tmp_path / "h.yml"
    f.write_text(f"RantzerNav-v0:\n  {body}\n")
    with pytest.raises(ValueError, match=match):
        load_hyperparams(f, "RantzerNav-v0", algo)


def test_log_std_floor_is_read_and_typed(tmp_path: Path) -> None:
    f = tmp_path / "h.yml"
    f.write_text("RantzerNav-v1:\n  log_std_floor: -2\n  policy_kwargs: {log_std_init: -1.5}\n")
    hp = load_hyperparams(f, "RantzerNav-v1", "ppo")
    assert hp.log_std_floor == -2.0 and isinstance(hp.log_std_floor, float)
    assert "log_std_floor" not in hp.algo_kwargs  # a training option, not an argument of PPO()
    f.write_text("RantzerNav-v1:\n  n_envs: 2\n")
    assert load_hyperparams(f, "RantzerNav-v1", "ppo").log_std_floor is None
