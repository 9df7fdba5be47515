"""The robot's kinematics is part of the env of a bench run: the offset-point and gradient-tracking specs, the
pairing of policies and robots, and holonomic and unicycle rows of one suite on the same episodes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from rantzer_envs.bench import BenchConfig, run
from rantzer_envs.bench.actors import OFFSET_GAP_SHARE, episode_offset, narrowest_gap
from rantzer_envs.bench.episodes import Episode, SuiteContext
from rantzer_envs.bench.plan import default_policies
from rantzer_envs.bench.rollout import RunSettings, play
from rantzer_envs.bench.specs import DEFAULT_OFFSET, parse_policy
from rantzer_envs.bench.suites import SUITES, build_suite, random_suite
from rantzer_envs.bench.trap import trap_episode
from rantzer_envs.scenes.offset import max_offset, offset_scene

UNICYCLE = {"kinematics": "unicycle"}


def test_the_specs_parse_with_their_gains_and_suffixes() -> None:
    op = parse_policy("offset-point:safe")
    assert (op.kind, op.gain, op.offset, op.speed, op.integrator) == (
        "offset-point",
        "safe",
        DEFAULT_OFFSET,
        "rescaled",
        "flow",
    )
    op = parse_policy("offset-point:paper=2:l=0.03:euler:gradient")
    assert (op.gain, op.factor, op.offset, op.integrator, op.speed) == ("paper", 2.0, 0.03, "euler", "gradient")
    gt = parse_policy("gradient-tracking:k=0.5:track=2")
    assert (gt.kind, gt.gain, gt.track) == ("gradient-tracking", 0.5, 2.0)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("offset-point:", "must be offset-point:GAIN"),
        ("offset-point:fast", "unknown analytic mode 'fast'"),
        ("offset-point:safe:l=0", "l='0' must be a finite number > 0"),
        ("offset-point:safe:track=2", "suffix 'track=2' is not one of offset-point's"),
        ("gradient-tracking:paper:l=0.1", "suffix 'l=0.1' is not one of gradient-tracking's"),
        ("offset-point:safe:l=0.1:l=0.2", "two l suffixes"),
    ],
)
def test_bad_specs_name_the_rule(text: str, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        parse_policy(text)


@pytest.mark.parametrize(
    ("policy", "env_args", "needle"),
    [
        ("analytic:paper", UNICYCLE, "kinematics='unicycle'; use offset-point:GAIN"),
        ("offset-point:safe", {}, "give the robot with --env-arg kinematics=unicycle"),
        ("sb3:PPO:baselines/models/ppo-trap-RantzerNav-v1.zip", UNICYCLE, "was trained with kinematics='holonomic'"),
    ],
)
def test_a_policy_must_command_the_runs_robot(policy: str, env_args: dict[str, str], needle: str) -> None:
    config = BenchConfig(suites=["random"], episodes=2, policies=[policy], env_args=env_args, plots=False)
    with pytest.raises(ValueError, match=needle):
        run(config)


def test_default_policies_follow_the_robot() -> None:
    assert default_policies("nav", kinematics="holonomic")[:2] == ["analytic:paper", "analytic:safe"]
    unicycle = default_policies("nav", kinematics="unicycle")
    assert unicycle[:2] == ["offset-point:safe", "gradient-tracking:paper"]
    assert default_policies("nav", kinematics="diff_drive") == ["offset-point:safe", "gradient-tracking:paper"]


def test_the_offset_is_capped_where_the_scene_allows_less() -> None:
    episodes = random_suite(30, seed=0)
    spec = parse_policy("offset-point:safe:l=0.5")
    for e in episodes:
        limit = max_offset(e.scene)
        offset = episode_offset(spec, e)
        assert offset == min(0.5, 0.5 * limit)
        offset_scene(e.scene.with_start(None), offset)  # accepted
        with pytest.raises(ValueError, match="offset="):
            offset_scene(e.scene.with_start(None), limit * (1 + 1e-6))
    assert any(episode_offset(spec, e) < 0.5 for e in episodes)


def test_holonomic_and_unicycle_rows_play_the_same_episodes(tmp_path: Path) -> None:
    common = {"suites": ["random"], "episodes": 3, "seed": 0, "workers": 1, "plots": False}
    holo = run(BenchConfig(policies=["analytic:paper"], **common), out=tmp_path / "holo")
    uni = run(
        BenchConfig(policies=["offset-point:paper", "gradient-tracking:paper"], env_args=UNICYCLE, **common),
        out=tmp_path / "uni",
    )
    seeds = {r.policy: [e.seed for e in uni.episodes if e.policy == r.policy] for r in uni.episodes}
    assert all(s == [e.seed for e in holo.episodes] for s in seeds.values())
    straight = [e.straight_line for e in holo.episodes]
    for policy in seeds:
        assert np.allclose([e.straight_line for e in uni.episodes if e.policy == policy], straight)
    doc = json.loads((tmp_path / "uni" / "results.json").read_text())
    assert doc["config"]["env_args"] == UNICYCLE


#: The episodes of the seed-0 unicycle run where ``offset-point:safe`` stalled before its default offset was capped
#: at a share of the narrowest gap.
FORMER_STALLS = {"trap": 18, "forest": 12}


def _formerly_stalled() -> list[tuple[Episode, RunSettings]]:
    """Trap episode 18 and forest episode 12 of the seed-0 unicycle run, where ``offset-point:safe`` with ``l = 0.01``
    stalled at a spurious minimum of the inflated scene: in what that inflation left of the trap's gap 0.0202
    (0.0005), and in the corner between two forest discs 0.0163 apart that it made overlap."""
    ctx = SuiteContext(seed=0, episodes=FORMER_STALLS["forest"] + 1, env_args=tuple(UNICYCLE.items()))
    k = FORMER_STALLS["trap"]
    trap = trap_episode(k, ctx.seeds(k + 1)[k], ctx.env_args)
    forest = build_suite("nav", "forest", ctx)[FORMER_STALLS["forest"]]
    settings = RunSettings(env_args=ctx.env_args)
    return [(trap, settings), (forest, dataclasses.replace(settings, max_steps=SUITES[("nav", "forest")].max_steps))]


@pytest.mark.slow
def test_the_default_offset_keeps_half_of_the_narrowest_gap_and_the_former_stalls_succeed() -> None:
    default, given = parse_policy("offset-point:safe"), parse_policy("offset-point:safe:l=0.01")
    assert not default.offset_given and given.offset_given
    for episode, settings in _formerly_stalled():
        gap = narrowest_gap(episode.scene.with_start(None))
        assert gap < 4 * DEFAULT_OFFSET  # the cap bites: the default l = 0.01 would nearly close it
        assert episode_offset(default, episode) == OFFSET_GAP_SHARE * gap
        assert episode_offset(given, episode) == DEFAULT_OFFSET  # an explicit l is the user's
        (result,) = play(default, [episode], settings)
        assert (result.episode, result.outcome) == (FORMER_STALLS[episode.suite], "success")
