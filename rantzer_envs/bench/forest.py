"""The ``forest`` suite: the large-world preset ``forest`` with seeded goals and starts far apart.

Every episode runs on the 2500 discs of the preset ``forest`` (an 80 x 80 arena, see
:func:`rantzer_envs.scenes.presets.forest`) with its own goal and start. Episodes come in groups of
:data:`STARTS_PER_GOAL` that share a goal: the goal of group ``g`` is drawn from
``numpy.random.default_rng([s, GOAL_STREAM])`` with ``s`` the reset seed of the group's first episode, the
start of episode ``k`` from ``default_rng([s_k, START_STREAM])`` with its own reset seed ``s_k``. Both are
uniform points of the arena outside every repulsion zone, drawn by the env's own rule for random starts
(:func:`~rantzer_envs.scenes.sampling.draw_free_points`: ``beta >= d`` for every obstacle, 0.25 from the
walls); a start is redrawn until it lies at least :data:`~rantzer_envs.bench.suites.FOREST_MIN_DISTANCE`
(40) from its goal, and the env checks it as any fixed scene's start. The step budget is
:data:`~rantzer_envs.bench.suites.FOREST_MAX_STEPS` (3000 steps of 0.1: a path of up to 300 at ``v_max``).

Goals are shared because the auditor's safe gain (``analytic:safe``) belongs to a goal, not to a start,
and costs about a minute for the forest: a group's episodes need one audit.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from rantzer_envs.bench.episodes import FOREST_EPISODES, FOREST_MIN_DISTANCE, Episode, SuiteContext
from rantzer_envs.scenes.model import NavScene, Point

#: Episodes that share a goal.
STARTS_PER_GOAL = 5
#: Second words of the goal and start seeds (``default_rng([seed, STREAM])``): not the env's own stream.
GOAL_STREAM = 0x474F414C
START_STREAM = 0x53545254
#: Draws of a start before giving up (about a third of the arena lies 40 or more from a goal).
MAX_DRAWS = 1000


def _free_points(base: NavScene) -> Callable[[np.random.Generator], Point]:
    """``draw(rng)``: the env's next random start of ``base`` from ``rng``."""
    from rantzer_envs.scenes.sampling import draw_free_points, scene_free_space

    assert base.arena is not None
    space = scene_free_space(base, base.arena)

    def draw(rng: np.random.Generator) -> Point:
        p = draw_free_points([rng], space, f"scene {base.name!r}")[0].tolist()
        return (p[0], p[1])

    return draw


def forest_goal(seed: int) -> Point:
    """The goal of the group whose first episode has reset seed ``seed``."""
    from rantzer_envs.scenes.presets import forest

    return _free_points(forest())(np.random.default_rng([seed, GOAL_STREAM]))


def forest_start(seed: int, goal: Point) -> Point:
    """The start of the episode with reset seed ``seed``: at least ``FOREST_MIN_DISTANCE`` from ``goal``."""
    from rantzer_envs.scenes.presets import forest

    rng = np.random.default_rng([seed, START_STREAM])
    draw = _free_points(forest())
    for _ in range(MAX_DRAWS):
        p = draw(rng)
        if math.hypot(p[0] - goal[0], p[1] - goal[1]) >= FOREST_MIN_DISTANCE:
            return p
    raise RuntimeError(f"forest suite: no start {FOREST_MIN_DISTANCE} from goal {goal} in {MAX_DRAWS} draws")


def forest_suite(ctx: SuiteContext) -> tuple[Episode, ...]:
    """The ``forest`` suite of a context (``ctx.count(20)`` episodes)."""
    from rantzer_envs.scenes.presets import forest

    base = forest()
    seeds = ctx.seeds(ctx.count(FOREST_EPISODES))
    out = []
    scene = base
    for k, s in enumerate(seeds):
        if k % STARTS_PER_GOAL == 0:
            goal = forest_goal(s)
            scene = NavScene(
                goal=goal,
                repulsion=base.repulsion,
                obstacles=base.obstacles,
                robot_radius=base.robot_radius,
                arena=base.arena,
                name="forest",
            )
        episode_scene = scene.with_start(forest_start(s, scene.goal))
        out.append(Episode("forest", k, s, episode_scene, env_scene=episode_scene))
    return tuple(out)
