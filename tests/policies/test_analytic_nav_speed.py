"""The rescaled analytic flow: the curves of -grad phi at a gain-independent speed, the same outcomes.

A positive rescaling of the field keeps its integral curves (docs/theory.md, "What is true"), so the
rescaled policy must reach the goal exactly where the paper's ``u = -grad phi`` does and stall at the same
spurious minimum where it is trapped; only the time along the curve changes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rantzer_envs  # noqa: F401  (registers the ids)
from rantzer_envs.core.flow import speed_rescaling
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy
from rantzer_envs.scenes.presets import FIG1_REPULSION

#: A robot whose position moves less than this per step for STALL_STEPS steps is trapped.
STALL_MOVE = 1e-6
STALL_STEPS = 50


def _obs(
    goal: tuple[float, float], obstacle: tuple[float, float, float] | None
) -> tuple[NavObservationLayout, np.ndarray]:
    layout = NavObservationLayout("table", max_obstacles=2)
    rows = [] if obstacle is None else [obstacle]
    return layout, layout.encode_xy(goal[0], goal[1], rows)


def test_rescaled_velocity_is_the_gradient_direction_at_the_rescaled_speed() -> None:
    layout, obs = _obs((3.0, 1.0), (1.0, 0.2, 0.5))
    for k_a in (1e-3, 0.05, 5.0):
        plain = AnalyticNavPolicy(layout, FIG1_REPULSION, k_a, 1.0).velocity(obs)
        fast = AnalyticNavPolicy(layout, FIG1_REPULSION, k_a, 1.0, speed="rescaled").velocity(obs)
        assert np.linalg.norm(fast) == pytest.approx(1.0, rel=1e-12)  # v_max, whatever the gain
        np.testing.assert_allclose(fast, plain / np.linalg.norm(plain), rtol=1e-12)
    # within slow_radius of the goal the speed is v_max |q* - q| / slow_radius
    layout, near = _obs((0.03, 0.04), None)
    u = AnalyticNavPolicy(layout, FIG1_REPULSION, 0.01, 2.0, speed="rescaled", slow_radius=0.2).velocity(near)
    assert np.linalg.norm(u) == pytest.approx(2.0 * 0.05 / 0.2, rel=1e-6)  # float32 observation
    # the default slow radius is one period's travel: an Euler step from inside it lands on the goal
    p = AnalyticNavPolicy(layout, FIG1_REPULSION, 0.01, 1.0, speed="rescaled", integrator="euler")
    np.testing.assert_allclose(p.displacement(near), [0.03, 0.04], atol=1e-7)  # float32 observation


def test_speed_rescaling_is_zero_at_rest_points() -> None:
    s = speed_rescaling(np.array([[1.0, 0.0], [0.0, 0.0]]), np.zeros((2, 2)), speed=1.0, slow_radius=0.1)
    np.testing.assert_array_equal(s, [0.0, 0.0])


@pytest.mark.parametrize("integrator", ["flow", "euler"])
def test_rescaled_displacement_is_gain_independent_in_free_space(integrator: str) -> None:
    layout, obs = _obs((4.0, -3.0), None)
    steps = [
        AnalyticNavPolicy(layout, FIG1_REPULSION, k, 1.0, integrator=integrator, speed="rescaled").displacement(obs)
        for k in (1e-4, 1e-2, 1.0)
    ]
    for s in steps:  # v_max dt towards the goal whatever the gain (the implicit flow step: within 1%)
        np.testing.assert_allclose(s, steps[0], rtol=1e-9)
        np.testing.assert_allclose(s / np.linalg.norm(s), [0.8, -0.6], rtol=1e-6)
        assert 0.099 < np.linalg.norm(s) <= 0.1 + 1e-9
    slow = AnalyticNavPolicy(layout, FIG1_REPULSION, 1e-4, 1.0, integrator=integrator).displacement(obs)
    assert np.linalg.norm(slow) < 2e-4  # the unscaled flow crawls at a small gain: 2 k_a |q* - q| dt


def test_bad_speed_and_slow_radius_are_named() -> None:
    layout, _ = _obs((1.0, 0.0), None)
    with pytest.raises(ValueError, match=r"speed='fast': must be one of \('gradient', 'rescaled'\)"):
        AnalyticNavPolicy(layout, FIG1_REPULSION, 1.0, 1.0, speed="fast")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="slow_radius"):
        AnalyticNavPolicy(layout, FIG1_REPULSION, 1.0, 1.0, speed="rescaled", slow_radius=0.0)


def _run_single(scene: str, gain: str, speed: str, max_steps: int) -> tuple[str, np.ndarray]:
    """Outcome class (reached / trapped / collision) of one episode, and the final position."""
    env = gym.make("RantzerNav-v1", scene=scene, max_episode_steps=max_steps)
    obs, info = env.reset(seed=0)
    policy = AnalyticNavPolicy.for_env(env, gain, speed=speed)  # type: ignore[arg-type]
    still = 0
    for _ in range(max_steps):
        before = env.unwrapped.position
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            break
        still = still + 1 if np.linalg.norm(env.unwrapped.position - before) < STALL_MOVE else 0
        if still >= STALL_STEPS:
            break
    position = env.unwrapped.position
    if info["is_success"]:
        return "reached", position
    return ("collision" if info["collision"] else "trapped"), position


@pytest.mark.parametrize("scene", ["paper-fig1", "paper-fig1-narrow", "gap-trap"])
@pytest.mark.parametrize("gain", ["paper", "safe"])
def test_same_outcome_on_the_paper_scenes(scene: str, gain: str) -> None:
    plain, q_plain = _run_single(scene, gain, "gradient", 2000)
    fast, q_fast = _run_single(scene, gain, "rescaled", 2000)
    assert plain == fast, (plain, fast)
    assert plain in ("reached", "trapped")
    if plain == "trapped":  # the same spurious minimum
        np.testing.assert_allclose(q_fast, q_plain, atol=1e-3)
    # the paper's figures: paper-fig1 is reached at 1.1 M m1; the narrow gap and the gap trap trap it
    expected = "reached" if gain == "safe" or scene == "paper-fig1" else "trapped"
    assert plain == expected


def _run_batch(speed: str, rows: int, seed: int, max_steps: int) -> tuple[list[str], np.ndarray]:
    """First-episode outcome class of every row of the batched env (random scenes, paper gains from the infos)."""
    env = gym.make_vec("RantzerNav-v1", num_envs=rows, vectorization_mode="vector_entry_point", report_gains=("paper",))
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    policy = AnalyticNavPolicy(base.layout, base.scene_at(0).repulsion, 1.0, 1.0, speed=speed)  # type: ignore[arg-type]
    policy.update_gains(info, "paper")
    outcome = [""] * rows
    final = np.zeros((rows, 2))
    still = np.zeros(rows, dtype=np.int64)
    for _ in range(max_steps):
        before = base.positions
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        moved = np.linalg.norm(base.positions - before, axis=1)
        still = np.where(moved < STALL_MOVE, still + 1, 0)
        for i in range(rows):
            if outcome[i]:
                continue
            if terminated[i] or truncated[i]:
                outcome[i] = "reached" if info["is_success"][i] else "collision" if info["collision"][i] else "trapped"
                final[i] = base.positions[i]
            elif still[i] >= STALL_STEPS:
                outcome[i] = "trapped"
                final[i] = base.positions[i]
        if all(outcome):
            break
        policy.update_gains(info, "paper")  # rows that ended are auto-reset: their later episodes do not count
    return [o or "trapped" for o in outcome], final


def test_same_outcome_on_100_random_scenes() -> None:
    plain, q_plain = _run_batch("gradient", 100, 5_000, 1500)
    fast, q_fast = _run_batch("rescaled", 100, 5_000, 1500)
    assert plain == fast
    counts = {c: plain.count(c) for c in ("reached", "trapped", "collision")}
    assert counts["reached"] >= 95, counts  # the paper gain reaches almost every random scene
    trapped = [i for i, c in enumerate(plain) if c == "trapped"]
    np.testing.assert_allclose(q_fast[trapped], q_plain[trapped], atol=1e-3)  # at the same minima


@pytest.mark.slow
def test_safe_gain_has_no_timeouts_on_the_default_random_suite() -> None:
    """``analytic:safe`` is rescaled by default: the crawl of tiny safe gains (24% timeouts unscaled) is gone."""
    from rantzer_envs.bench import BenchConfig, run

    results = run(BenchConfig(suites=["random"], episodes=200, policies=["analytic:safe"], workers=1, plots=False))
    records = results.records()
    outcomes = [r["outcome"] for r in records]
    assert len(outcomes) == 200
    assert outcomes.count("timeout") == 0
    assert outcomes.count("collision") == 0  # the flow is kept inside the arena
    # a safe gain leaves no spurious minimum of phi; the arena walls are not in phi, so a curve of -grad phi that
    # runs into a wall is held there (measured: one episode of 200)
    assert outcomes.count("stalled") <= 1
    assert outcomes.count("success") >= 198
