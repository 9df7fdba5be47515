"""RantzerNav rendering: headless rgb_array frames (layers where they belong) and a human window."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.envs.nav.render import BORDER, GOAL, OBSTACLE, ROBOT, heatmap_rgb
from rantzer_envs.envs.nav.single import RantzerNavEnv


@pytest.fixture(autouse=True)
def _headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")


def pixel(env: RantzerNavEnv, frame: np.ndarray, p: tuple[float, float]) -> tuple[int, ...]:
    (x0, y0), (x1, y1) = env.arena
    scale = (env.config.render_size - 2 * BORDER) / max(x1 - x0, y1 - y0)
    col = round(BORDER + (p[0] - x0) * scale)
    row = round(BORDER + (y1 - p[1]) * scale)
    return tuple(int(v) for v in frame[row, col])


def test_rgb_array_frame_shows_obstacles_goal_robot_and_trail() -> None:
    env = RantzerNavEnv(scene="paper-fig1", render_mode="rgb_array", render_size=256)
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.array([0.0, 1.0], dtype=np.float32))
    frame = env.render()
    assert frame is not None and frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    assert pixel(env, frame, (0.0, 0.0)) == OBSTACLE  # the middle obstacle's centre
    assert pixel(env, frame, (0.0, 3.0)) == GOAL
    assert pixel(env, frame, tuple(env.position)) == ROBOT
    assert pixel(env, frame, (0.05, -2.5)) != pixel(env, frame, (2.0, -2.5))  # the trail was drawn
    second = env.render()
    assert second is not frame and np.array_equal(second, frame)


def test_heat_map_follows_the_potential() -> None:
    plain = RantzerNavEnv(scene="paper-fig1", render_mode="rgb_array", render_size=128)
    heat = RantzerNavEnv(scene="paper-fig1", render_mode="rgb_array", render_size=128, heatmap_k_a=0.2)
    plain.reset(seed=0)
    heat.reset(seed=0)
    a, b = plain.render(), heat.render()
    assert a is not None and b is not None and not np.array_equal(a, b)
    scene = heat.scene
    assert scene is not None
    rgb = heatmap_rgb(scene, heat.arena, 0.2, 64)
    # phi grows away from the goal (top centre): the bottom corners are brighter than the goal's pixel.
    brightness = rgb.astype(int).sum(axis=-1)
    assert brightness[-1, 0] > brightness[8, 32] and brightness[-1, -1] > brightness[8, 32]


def test_human_mode_draws_on_reset_and_step_without_a_display() -> None:
    env = RantzerNavEnv(render_mode="human", render_size=128)
    env.reset(seed=1)
    env.step(np.array([0.1, 0.1], dtype=np.float32))
    assert env.render() is None
    env.close()


def test_render_before_reset_raises() -> None:
    env = RantzerNavEnv(render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        env.render()


def test_two_human_windows_survive_one_closing() -> None:
    a = RantzerNavEnv(render_mode="human", render_size=96)
    b = RantzerNavEnv(render_mode="human", render_size=96)
    a.reset(seed=0)
    b.reset(seed=1)
    a.close()  # quits pygame's display for the whole process
    b.step(np.array([0.1, 0.0], dtype=np.float32))
    assert b.render() is None
    b.close()
