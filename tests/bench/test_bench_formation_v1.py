"""The formation_v1 suites of ``rantzer bench``: seeded and paired, the trap suite's starts really trapped at the paper
gain (checked by the auditor's flow and an independent Newton solve), analytic gains, and bad input."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rantzer_envs.bench import BenchConfig, SuiteContext, build_plan, parse_policy, play, run
from rantzer_envs.bench import formation as fb
from rantzer_envs.bench.safe_gains import formation_k_f
from rantzer_envs.bench.suites import SUITES, build_suite
from rantzer_envs.scenes.model import FormationSpec

V1_SUITES = ("formation-random", "formation-swap", "formation-dense", "formation-passage", "formation-random16")


def _key(e: Any) -> tuple[Any, ...]:
    s = e.scene
    world = None if e.env_scene is None else (e.env_scene.obstacles, e.env_scene.arena)
    return (e.suite, e.episode, e.seed, s.edges, s.offsets, s.start, s.arena, world, e.env_args)


@pytest.mark.parametrize("name", V1_SUITES)
def test_suites_are_seeded(name: str) -> None:
    one = build_suite("formation", name, SuiteContext(seed=3, episodes=6))
    again = build_suite("formation", name, SuiteContext(seed=3, episodes=6))
    other = build_suite("formation", name, SuiteContext(seed=4, episodes=6))
    assert [_key(e) for e in one] == [_key(e) for e in again]
    assert [e.scene.start for e in one] != [e.scene.start for e in other]
    assert len({e.scene.start for e in one}) == 6  # every episode its own start
    for e in one:
        assert isinstance(e.scene, FormationSpec) and e.scene.start is not None and e.env_scene is not None


def test_suite_shapes_follow_their_rules() -> None:
    zone = fb.fp.ZONE_RADIUS
    for e in build_suite("formation", "formation-dense", SuiteContext(episodes=10)):
        p = np.asarray(e.scene.desired)
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.where(np.eye(len(p), dtype=bool), np.inf, 0.0)
        assert fb.DENSE_SPACING[0] * zone * (1 - 1e-9) <= d.min() <= fb.DENSE_SPACING[1] * zone * (1 + 1e-9)
    for e in build_suite("formation", "formation-swap", SuiteContext(episodes=10)):
        p = np.asarray(e.scene.desired) - np.mean(e.scene.desired, axis=0)
        start = np.asarray(e.scene.start)
        nearest = np.argmin(np.linalg.norm(start[:, None] - p[None], axis=-1), axis=1)
        assert sorted(nearest) == list(range(len(p)))  # each start is near one slot: a permutation of the shape
        assert np.any(nearest != np.arange(len(p)))  # ... and not the identity
        assert np.max(np.linalg.norm(start - p[nearest], axis=1)) <= fb.SWAP_JITTER + 1e-12
    sizes = [e.scene.num_robots for e in build_suite("formation", "formation-passage", SuiteContext(episodes=10))]
    assert all(4 <= n <= 8 for n in sizes)
    for e in build_suite("formation", "formation-passage", SuiteContext(episodes=4)):
        assert dict(e.env_args)["task"] == "goal" and len(e.env_scene.obstacles) > 0


@pytest.mark.parametrize("n", sorted(fb.LARGE_TEAMS))
def test_large_team_suites_have_exactly_n_robots(n: int) -> None:
    from rantzer_envs.envs.formation.v1.config import random_shape_arena

    episodes = build_suite("formation", f"formation-random{n}", SuiteContext(episodes=6))
    assert [e.scene.num_robots for e in episodes] == [n] * 6
    assert all(e.scene.arena == random_shape_arena(n) for e in episodes)
    shapes = [e.scene.offsets for e in episodes]
    assert shapes[0] == shapes[fb.STARTS_PER_SHAPE - 1] != shapes[fb.STARTS_PER_SHAPE]  # 5 starts per shape
    assert not SUITES[("formation", f"formation-random{n}")].default  # not in the default run


def test_every_policy_plays_the_same_episodes() -> None:
    episodes = build_suite("formation", "formation-swap", SuiteContext(episodes=3))
    for spec in ("zero", "analytic:paper", "analytic:k_f=3"):
        # the rollout checks that each engine starts where the suite says (RuntimeError otherwise)
        results = play(spec, episodes)
        assert [(r.seed, r.episode) for r in results] == [(e.seed, e.episode) for e in episodes]
    zero = play("zero", episodes)
    assert [r.outcome for r in zero] == ["stalled"] * 3  # nobody moves: a deadlock, never a success


def test_clearance_is_the_worlds() -> None:
    episodes = build_suite("formation", "formation-passage", SuiteContext(episodes=2))
    for e, r in zip(episodes, play("analytic:paper", episodes)):
        assert e.env_scene is not None and len(e.env_scene.obstacles) > 0
        centers = np.asarray(e.env_scene.centers)
        start = np.asarray(e.scene.start)
        first = np.linalg.norm(start[:, None] - centers[None], axis=-1) - np.asarray(e.env_scene.radii) - 0.1
        assert -1e-9 <= r.min_clearance <= first.min() + 1e-9  # never inside a disc, and no more than at the start


def test_runs_are_reproducible_and_paired() -> None:
    cfg = BenchConfig(
        env="formation",
        suites=["formation-random", "formation-passage"],
        episodes=2,
        policies=["analytic:paper", "zero"],
        workers=1,
        plots=False,
    )
    a, b = run(cfg), run(cfg)
    rows = [(r.policy, r.suite, r.seed, r.outcome, r.steps, r.final_distance) for r in a.episodes]
    assert rows == [(r.policy, r.suite, r.seed, r.outcome, r.steps, r.final_distance) for r in b.episodes]
    for suite in cfg.suites or ():
        seeds = {p: [r.seed for r in a.episodes if r.policy == p and r.suite == suite] for p in cfg.policies or ()}
        assert seeds["analytic:paper"] == seeds["zero"] and len(seeds["zero"]) == 2


def test_trap_starts_are_trapped_at_the_paper_gain() -> None:
    from rantzer_envs.audit.flows import formation_flow
    from rantzer_envs.audit.formation_critical import formation_gradient, formation_hessian, translation_complement
    from rantzer_envs.core.flow import FlowOutcome

    episodes = build_suite("formation", "formation-trap", SuiteContext(episodes=2))
    assert [e.scene.name for e in episodes] == list(fb.TRAP_PRESETS)
    for e in episodes:
        spec = e.scene
        k_p = fb.paper_gain(spec)
        start = np.asarray(spec.start)
        # the auditor's flow, longer than the suite's certification, never reaches the formation
        flow = formation_flow(spec, k_p, start[None], dt=0.01, max_speed=0.05, max_steps=20_000)
        assert int(flow.outcome[0]) != FlowOutcome.CONVERGED
        # an independent Newton solve from the flow's end: a critical point, positive definite modulo translation
        q = flow.final[0].copy()
        for _ in range(50):
            g = formation_gradient(spec, k_p, q).reshape(-1)
            h = formation_hessian(spec, k_p, q)
            q = q - np.linalg.lstsq(h, g, rcond=None)[0].reshape(q.shape)
        assert np.linalg.norm(formation_gradient(spec, k_p, q)) < 1e-9
        basis = translation_complement(spec.num_robots)
        assert np.linalg.eigvalsh(basis.T @ formation_hessian(spec, k_p, q) @ basis).min() > 0
        err = q[spec.edge_array[:, 0]] - q[spec.edge_array[:, 1]] - spec.offset_array
        assert np.max(np.linalg.norm(err, axis=1)) > 0.1 * np.min(np.linalg.norm(spec.offset_array, axis=1))
        assert e.safe_gain is not None and e.safe_gain > k_p  # the safe gain of a shape with a spurious minimum
    paper = play("analytic:paper", episodes)
    safe = play("analytic:k_f=safe", episodes)
    assert [r.outcome for r in paper] == ["stalled", "stalled"]
    assert [r.outcome for r in safe] == ["success", "success"]  # by construction (the suite keeps such starts)


def test_analytic_gains() -> None:
    spec = fb.fp.square()
    k_p = fb.paper_gain(spec)
    assert formation_k_f(spec, "paper", None, None) == pytest.approx(k_p)
    assert formation_k_f(spec, "paper", 2.0, None) == pytest.approx(2.0 / 1.1 * k_p)
    assert formation_k_f(spec, "safe", None, 0.0) == pytest.approx(k_p)  # no spurious minimum found
    assert formation_k_f(spec, "safe", None, 10.0) == pytest.approx(11.0)
    assert formation_k_f(spec, "safe", None, 0.1 * k_p) == pytest.approx(k_p)  # never below the paper gain
    assert formation_k_f(spec, 0.7, None, None) == 0.7
    assert parse_policy("analytic:k_f=safe", "formation").gain == "safe"
    assert parse_policy("analytic:safe", "formation").gain == "safe"


def test_versions() -> None:
    v1 = build_plan(BenchConfig(env="formation", policies=["zero"], episodes=1, suites=["formation-random"]))
    assert v1.env_version(v1.policies[0]) == 1
    v0 = BenchConfig(env="formation", env_version=0, policies=["zero"], episodes=1)
    assert list(build_plan(v0).suites) == ["preset", "random"] or list(build_plan(v0).suites) == ["random"]
    assert BenchConfig(env="formation", formation="square").default_env_version == 0  # the v0 suites' formation
    with pytest.raises(ValueError, match="needs env_version=0"):
        BenchConfig(env="formation", formation="square", env_version=1)
    # a v1 policy skips the v0 suites, with a note
    plan = build_plan(BenchConfig(env="formation", suites=["random"], policies=["zero"], episodes=1))
    assert not plan.jobs(plan.policies, record=False) and "skips that suite" in plan.notes[0]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"suites": ["trap"]}, "--suite trap: is a nav suite"),
        ({"suites": ["formation-nope"]}, "is not a suite"),
        ({"policies": ["analytic:k_f=-1"]}, "k_f='-1' must be a finite number > 0"),
        ({"policies": ["analytic:k_f=fast"]}, "k_f='fast' must be a number"),
        ({"policies": ["analytic:k=1"]}, "takes analytic:k_f="),
        ({"env_args": {"kinematics": "unicycle"}}, "env_args.kinematics='unicycle': the formation suites' policies"),
        ({"env_args": {"bogus": 1}}, "unknown keyword argument.*bogus"),
    ],
)
def test_bad_input(kwargs: dict[str, Any], needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        build_plan(BenchConfig(env="formation", **kwargs))


def test_formation_v1_arguments_are_formation_v1s() -> None:
    """A formation_v1 run's env_args are checked by formation_v1 (which takes max_obstacles), not by formation_v0."""
    plan = build_plan(
        BenchConfig(env="formation", suites=["formation-swap"], policies=["analytic:paper"], episodes=1,
                    env_args={"max_obstacles": 6})
    )  # fmt: skip
    assert plan.config.env_args == (("max_obstacles", 6),)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--suite", "trap"], "--suite trap"),
        (["--policy", "analytic:k_f=0"], "k_f='0'"),
        (["--policy", "analytic:k_f=nan"], "k_f='nan'"),
    ],
)
def test_cli_bad_input_is_one_line(bench: Any, args: list[str], needle: str) -> None:
    proc = bench(["--env", "formation", *args, "--quiet"])
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and needle in proc.stderr


def test_team_checkpoint_obs_kwargs(tmp_path: Path) -> None:
    import gymnasium as gym
    from stable_baselines3 import PPO

    from rantzer_envs.envs.formation.v1.engine import FormationBatch

    ok = {"max_degree": 8, "max_sensed": 8, "max_obstacles": 4}
    space = FormationBatch(1, formation="square", **ok).single_observation_space

    class Dummy(gym.Env[np.ndarray, np.ndarray]):
        observation_space = space
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

    model = PPO("MlpPolicy", Dummy(), n_steps=64, batch_size=32, seed=0, device="cpu")
    path = tmp_path / "team.zip"
    model.save(str(path))
    spec = f"sb3:PPO:{path}"
    cfg = {"env": "formation", "suites": ["formation-random"], "episodes": 1, "policies": [spec], "workers": 1}
    path.with_suffix(".json").write_text(json.dumps({"env": "formation_v1", "obs_kwargs": ok}))
    results = run(BenchConfig(**cfg, plots=False))  # type: ignore[arg-type]
    assert len(results.episodes) == 1
    path.with_suffix(".json").write_text(json.dumps({"env": "formation_v1", "obs_kwargs": {**ok, "max_degree": 1}}))
    with pytest.raises(ValueError, match=r"its obs_kwargs .* do not fit episode 0 of suite 'formation-random'"):
        build_plan(BenchConfig(**cfg))  # type: ignore[arg-type]
    path.with_suffix(".json").write_text(json.dumps({"env": "formation_v1", "obs_kwargs": {**ok, "max_sensed": 2}}))
    with pytest.raises(ValueError, match="takes observations"):
        build_plan(BenchConfig(**cfg))  # type: ignore[arg-type]
