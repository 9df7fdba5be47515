"""Env versions in the bench: v1 by default, checkpoints on the version they were trained on, paired episodes."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from rantzer_envs.bench import BenchConfig, run
from rantzer_envs.bench.plan import build_plan
from rantzer_envs.bench.rollout import Job, NavSim, RunSettings, _check_starts
from rantzer_envs.bench.specs import parse_policy
from rantzer_envs.envs.nav.single import RantzerNavEnv

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "baselines" / "models" / "ppo-RantzerNav-v0.zip"
PPO_SPEC = f"sb3:PPO:{SHIPPED}"


def _tiny_model(tmp_path: Path, name: str, **env_kwargs: object) -> Path:
    import gymnasium as gym
    from stable_baselines3 import PPO

    import rantzer_envs  # noqa: F401  (registers the envs)

    model = PPO("MlpPolicy", gym.make("RantzerNav-v1", **env_kwargs), n_steps=32, batch_size=32, seed=0, device="cpu")
    path = tmp_path / name
    model.save(str(path))
    return path


def test_defaults_are_v1() -> None:
    config = BenchConfig(suites=["paper"], policies=["analytic:paper", "zero", "random"], workers=1, plots=False)
    assert config.env_version is None and config.default_env_version == 1
    plan = build_plan(config)
    jobs = plan.jobs(plan.policies, record=False)
    assert {job.env_version for job in jobs} == {1}
    first = list(jobs[0].episodes[:1])
    sim = NavSim(first, jobs[0].episode_env_args(first[0]), batched=True)
    assert sim.env.config.version == 1 and sim.reset(first).obs.shape == (1, 46)
    assert plan.config_block()["env_version"] == 1
    # a job built by hand (no version) runs on v1 too
    assert dict(Job(plan.policies[0], jobs[0].episodes, RunSettings()).episode_env_args(first[0]))["version"] == 1


def test_explicit_env_version_sets_the_other_policies() -> None:
    from rantzer_envs.bench.cli import add_arguments, config_from_args
    from rantzer_envs.cli import OneLineParser

    parser = OneLineParser(prog="rantzer bench")
    add_arguments(parser)
    assert config_from_args(parser.parse_args(["--env-version", "0"])).env_version == 0
    assert config_from_args(parser.parse_args(["--env-version", "v1"])).env_version == 1
    plan = build_plan(BenchConfig(env_version=0, suites=["paper"], policies=["analytic:paper", PPO_SPEC]))
    assert {job.env_version for job in plan.jobs(plan.policies, record=False)} == {0}
    assert plan.config_block()["policy_env_versions"] == {"analytic:paper": 0, PPO_SPEC: 0}
    assert plan.notes == ()  # the checkpoint runs on the run's version: nothing to say


def test_shipped_v0_checkpoint_benches_on_v0_as_before() -> None:
    """Beside v1 analytic policies, the v0 checkpoint gives the episodes of an all-v0 run (the former bench)."""
    policies = [PPO_SPEC, "analytic:paper"]
    config = BenchConfig(suites=["paper", "random"], episodes=6, policies=policies, workers=1, plots=False)
    mixed = run(config)
    assert mixed.plan.env_version(mixed.plan.policies[0]) == 0
    assert mixed.plan.env_version(mixed.plan.policies[1]) == 1
    assert mixed.notes == [f"{PPO_SPEC} runs on RantzerNav-v0 (from ppo-RantzerNav-v0.json); same scenes and starts"]
    all_v0 = run(dataclasses.replace(config, env_version=0))
    assert mixed.records() == all_v0.records()  # the checkpoint's rows, and analytic:paper's too
    ppo = [r for r in mixed.episodes if r.policy == PPO_SPEC]
    # the figures of README's and baselines/README.md's bench tables (seed 0)
    paper = {r.scene: r for r in ppo if r.suite == "paper"}
    assert [(s, paper[s].outcome, paper[s].steps) for s in ("paper-fig1", "paper-fig1-narrow", "gap-trap")] == [
        ("paper-fig1", "stalled", 130),
        ("paper-fig1-narrow", "stalled", 130),
        ("gap-trap", "success", 35),
    ]
    # 0.00134 in the tables; torch's CPU kernels round the policy's outputs differently on other processors
    # (0.00133534 on one, 0.00133543 on another), so the figure holds to the tables' three digits
    assert paper["gap-trap"].min_clearance == pytest.approx(0.001335, rel=1e-3)
    # the random suite's seeded scenes are those of the episode sampler (rantzer_envs.scenes.sampling)
    assert [r.steps for r in ppo if r.suite == "random"][:3] == [65, 98, 107]
    # paired: every policy ran the same seeds on the same scenes
    keys = {p: [(r.suite, r.episode, r.seed, r.scene) for r in mixed.episodes if r.policy == p] for p in policies}
    assert keys[PPO_SPEC] == keys["analytic:paper"]


def test_checkpoint_without_metadata_runs_on_the_version_its_shape_fits(tmp_path: Path) -> None:
    bare = tmp_path / "bare-v0.zip"
    shutil.copy(SHIPPED, bare)  # the zip without its JSON
    v1 = _tiny_model(tmp_path, "tiny-v1.zip")
    specs = [f"sb3:PPO:{bare}", f"sb3:PPO:{v1}"]
    plan = build_plan(BenchConfig(env_version=1, suites=["paper"], policies=specs))
    assert [plan.env_version(p) for p in plan.policies] == [0, 1]
    assert plan.notes == (
        f"sb3:PPO:{bare} runs on RantzerNav-v0 (from its observation shape (34,)); same scenes and starts",
    )


def test_ambiguous_checkpoint_needs_env_version(tmp_path: Path) -> None:
    lidar = {"observation_mode": "lidar", "num_rays": 16}  # the same 18 floats in both versions
    spec = f"sb3:PPO:{_tiny_model(tmp_path, 'lidar.zip', **lidar)}"
    config = BenchConfig(suites=["paper"], policies=[spec], env_args=lidar)
    with pytest.raises(ValueError, match=r"fits both versions; give the version with env_version"):
        build_plan(config)
    plan = build_plan(dataclasses.replace(config, env_version=0))
    assert plan.env_version(plan.policies[0]) == 0


@pytest.mark.parametrize(
    ("meta", "needle"),
    [
        ("{not json", "is not valid JSON"),
        ('["RantzerNav-v0"]', "must hold a JSON object"),
        ('{"env_version": 3}', "env_version=3: must be one of 0, 1"),
        ('{"env": "RantzerNav-v1"}', r"takes observations \(34,\) .* RantzerNav-v1 has observations \(46,\)"),
    ],
)
def test_bad_or_contradicting_metadata_is_an_error(tmp_path: Path, meta: str, needle: str) -> None:
    zip_path = tmp_path / "m.zip"
    shutil.copy(SHIPPED, zip_path)
    (tmp_path / "m.json").write_text(meta)
    with pytest.raises(ValueError, match=needle):
        build_plan(BenchConfig(suites=["paper"], policies=[f"sb3:PPO:{zip_path}"]))


def test_both_versions_play_the_episodes_of_the_one_sampler() -> None:
    """The pairing of policies on different versions: the suite's episodes do not depend on the version (drawn by
    the one episode sampler), and every engine plays the episode it is given, though RantzerNav-v0's own seeded
    resets keep their first draws."""
    config = BenchConfig(suites=["paper", "random"], episodes=20, policies=["zero"])
    plan = build_plan(config)
    assert plan.suites == build_plan(dataclasses.replace(config, env_version=0)).suites
    v0, v1 = RantzerNavEnv(version=0), RantzerNavEnv(version=1)
    differ = 0
    for episode in plan.suites["random"]:
        v1.reset(seed=episode.seed)
        assert v1.scene == episode.scene  # the suite's episode is v1's seeded draw
        v0.reset(seed=episode.seed)
        differ += v0.scene != episode.scene
        v0.reset(seed=episode.seed, options={"scene": episode.scene})  # given: played as drawn
        assert v0.scene == episode.scene and np.array_equal(v0.position, episode.scene.start)
    assert differ == 20  # v0's own draws are its first sampler's


def test_an_episode_is_played_from_its_start_and_a_row_elsewhere_is_refused() -> None:
    plan = build_plan(BenchConfig(suites=["paper"], policies=["zero"]))
    episode = plan.suites["paper"][0]
    x, y = episode.scene.start  # type: ignore[union-attr, misc]
    # the suite says another start than the env's scene (env_scene keeps the original start): it is played
    moved = dataclasses.replace(episode, scene=episode.scene.with_start((x + 1e-3, y)))  # type: ignore[union-attr]
    for batched in (True, False):
        job = Job(parse_policy("zero"), (moved,), plan.settings, batched=batched, env_version=1)
        sim = NavSim([moved], job.episode_env_args(moved), batched)
        start = sim.reset([moved])
        np.testing.assert_array_equal(start.positions[0, 0], (x + 1e-3, y))
        _check_starts(job, [moved], start)
        with pytest.raises(RuntimeError, match="not at the suite's"):  # a row that did not play it
            _check_starts(job, [episode], start)
