"""Policy spec grammar, validation and loading errors."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from rantzer_envs.bench.specs import check_policy, load_user_policy, parse_policy

sys.path.insert(0, str(Path(__file__).parent))


@pytest.mark.parametrize(
    ("text", "kind", "gain", "factor"),
    [
        ("analytic:paper", "analytic", "paper", None),
        ("analytic:paper=2.5", "analytic", "paper", 2.5),
        ("analytic:safe", "analytic", "safe", None),
        ("analytic:k=0.2", "analytic", 0.2, None),
        ("analytic:k=0.2:euler", "analytic", 0.2, None),
        ("random", "random", None, None),
        ("zero", "zero", None, None),
    ],
)
def test_nav_specs(text: str, kind: str, gain: object, factor: object) -> None:
    spec = parse_policy(text)
    assert (spec.kind, spec.gain, spec.factor, spec.text) == (kind, gain, factor, text)


@pytest.mark.parametrize(
    ("text", "integrator", "speed"),
    [
        ("analytic:paper", "flow", "gradient"),
        ("analytic:safe", "flow", "rescaled"),
        ("analytic:safe:gradient", "flow", "gradient"),
        ("analytic:paper:rescaled", "flow", "rescaled"),
        ("analytic:paper=2:euler", "euler", "gradient"),
        ("analytic:k=0.2:rescaled:euler", "euler", "rescaled"),
        ("analytic:safe:euler", "euler", "rescaled"),
    ],
)
def test_integrator_and_speed_suffixes(text: str, integrator: str, speed: str) -> None:
    spec = parse_policy(text)
    assert (spec.integrator, spec.speed) == (integrator, speed)


@pytest.mark.parametrize(("text", "speed"), [("analytic:k=0.2", "gradient"), ("analytic:k=0.2:rescaled", "rescaled")])
def test_the_speed_reaches_the_policy(text: str, speed: str) -> None:
    import gymnasium as gym

    from rantzer_envs.bench.actors import make_actor
    from rantzer_envs.bench.suites import paper_suite

    episodes = paper_suite()[:2]
    env = gym.make_vec("RantzerNav-v1", num_envs=2, vectorization_mode="vector_entry_point")
    actor = make_actor(parse_policy(text), episodes, env=env)
    assert actor.policy.speed == speed  # type: ignore[attr-defined]


def test_formation_and_sb3_and_module_specs() -> None:
    assert parse_policy("analytic:k_f=0.5", "formation").gain == 0.5
    sb3 = parse_policy("sb3:SAC:dir/model:v1.zip")
    assert (sb3.kind, sb3.algo, sb3.path) == ("sb3", "SAC", "dir/model:v1.zip")
    mod = parse_policy("my_pkg.policies:make")
    assert (mod.kind, mod.target, mod.batched) == ("module", "my_pkg.policies:make", False)


@pytest.mark.parametrize(
    ("text", "env", "needle"),
    [
        ("analytic:fast", "nav", "unknown analytic mode"),
        ("analytic:k=-1", "nav", "must be a finite number > 0"),
        ("analytic:k=abc", "nav", "must be a number"),
        ("analytic:k_f=1", "nav", "takes analytic:k="),
        ("analytic:k=1", "formation", "takes analytic:k_f="),
        ("analytic:k_f=unsafe", "formation", "must be a number"),
        ("sb3:PPO", "nav", "sb3:ALGO:PATH.zip"),
        ("sb3:P-PO:x.zip", "nav", "not a class name"),
        ("ppo", "nav", "unknown policy spec"),
        ("", "nav", "non-empty"),
        ("1mod:thing", "nav", "unknown policy spec"),
        ("analytic:paper:rk4", "nav", "suffix 'rk4' must be one of flow, euler, gradient, rescaled"),
        ("analytic:paper:euler:flow", "nav", "two integrator suffixes"),
        ("analytic:safe:rescaled:gradient", "nav", "two speed suffixes"),
        ("analytic:paper:rescaled", "formation", "navigation only"),
        ("analytic:paper:euler", "formation", "navigation only"),
    ],
)
def test_bad_specs(text: str, env: str, needle: str) -> None:
    with pytest.raises(ValueError, match="policy") as err:
        parse_policy(text, env)  # type: ignore[arg-type]
    assert needle in str(err.value)


def test_sb3_unknown_algorithm_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown SB3 algorithm 'NOPE'"):
        check_policy(parse_policy(f"sb3:NOPE:{tmp_path / 'm.zip'}"))
    missing = tmp_path / "missing.zip"
    with pytest.raises(ValueError, match="does not exist") as err:
        check_policy(parse_policy(f"sb3:PPO:{missing}"))
    assert str(missing) in str(err.value)


def test_sb3_broken_zip_names_file_and_reason(tmp_path: Path) -> None:
    bad = tmp_path / "broken.zip"
    bad.write_bytes(b"this is not a zip archive")
    with pytest.raises(ValueError) as err:
        check_policy(parse_policy(f"sb3:ppo:{bad}"))
    msg = str(err.value)
    assert str(bad) in msg and "failed to load as PPO" in msg and "(" in msg


def test_user_policy_loading() -> None:
    obj = load_user_policy(parse_policy("bench_user_policy:StraightToGoal"))
    assert callable(obj.predict)  # a class is called to get the object
    assert load_user_policy(parse_policy("bench_user_policy:make_policy")).calls == 0
    with pytest.raises(ValueError, match="cannot import module"):
        load_user_policy(parse_policy("no_such_module_xyz:thing"))
    with pytest.raises(ValueError, match="has no attribute"):
        load_user_policy(parse_policy("bench_user_policy:missing"))
    with pytest.raises(ValueError, match="no predict method and is not callable"):
        load_user_policy(parse_policy("bench_user_policy:NOT_A_POLICY"))
