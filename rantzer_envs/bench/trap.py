"""The ``trap`` suite: random scenes with a planted gap trap, each certified by the auditor
(``docs/bench.md``, "How the suites are generated").

Episode ``k`` (reset seed ``s``) draws candidates from ``default_rng([s, TRAP_STREAM])`` (:func:`plant_trap`:
a random scene of :data:`PLANTED` obstacles fewer, two discs of one radius planted near the goal with a narrow
gap facing it, a start behind them outside every zone) until :func:`certify_trap` keeps one: (a) the auditor's
flow from the start at the paper gain stops at a certified spurious minimum, (b) ``analytic:paper`` on
``RantzerNav-v1`` does not reach the goal, (c) the auditor's safe gain ``sup T`` is finite and above the
paper gain (it is kept in the episode). Candidates depend on the seed alone."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rantzer_envs.bench.episodes import EnvArgs, Episode, SuiteContext, parallel_map
from rantzer_envs.bench.rollout import succeeds
from rantzer_envs.envs.nav.config import NavConfig, RandomScenes
from rantzer_envs.scenes.model import NavScene, Obstacle, Point

#: Episodes of the suite without ``--episodes``.
TRAP_EPISODES = 50
#: Surface gaps of the planted pair (the narrow end of the random scenes' ``narrow_gap_range``).
TRAP_GAPS = (0.02, 0.04)
#: Distance from the goal to the pair's centre.
TRAP_DISTANCE = (1.5, 2.5)
#: Depth of the start beyond the pair's repulsion zones, along the gap's axis.
START_DEPTH = (0.05, 0.55)
#: Largest lateral offset of the start, in units of half the pair's centre distance.
START_OFFSET = 0.5
#: Obstacles the random scene has fewer than ``random_scenes.num_obstacles`` (the planted pair).
PLANTED = 2
#: Candidates an episode may draw before giving up (a few are usually enough).
MAX_CANDIDATES = 200
#: The flow's final point and the auditor's spurious minimum agree to this distance.
MINIMUM_TOLERANCE = 1e-6
#: Second word of the candidates' seed (``default_rng([seed, TRAP_STREAM])``): not the env's own stream.
TRAP_STREAM = 0x54524150


@dataclass(frozen=True)
class TrapCertificate:
    """What the auditor found for a kept candidate: ``k_p = 1.1 M m1``, the spurious minimum the flow
    ends in, and the safe gain ``sup T``."""

    paper_gain: float
    minimum: Point
    safe_gain: float


def _random_spec(env_args: EnvArgs) -> tuple[NavConfig, RandomScenes]:
    """The run's env config and its ``random_scenes`` with :data:`PLANTED` obstacles fewer."""
    config = NavConfig.from_kwargs(**dict(env_args))
    spec = config.random_scenes
    return config, replace(spec, num_obstacles=max(0, spec.num_obstacles - PLANTED))


def plant_trap(rng: np.random.Generator, env_args: EnvArgs = ()) -> NavScene | None:
    """One candidate scene (steps 1 to 3 of the module docstring), or None when the draw does not fit."""
    from rantzer_envs.scenes.sampling import WALL_MARGIN, draw_scenes

    config, spec = _random_spec(env_args)
    drawn = draw_scenes([rng], spec, max_active=config.max_obstacles)
    g = drawn.goal[0].tolist()
    goal = (g[0], g[1])
    d, rr = spec.repulsion.d, spec.robot_radius
    r0, r1 = spec.radius_range
    r = r0 + (r1 - r0) * float(rng.random())
    gap = 2.0 * rr + TRAP_GAPS[0] + (TRAP_GAPS[1] - TRAP_GAPS[0]) * float(rng.random())
    dist = TRAP_DISTANCE[0] + (TRAP_DISTANCE[1] - TRAP_DISTANCE[0]) * float(rng.random())
    angle = 2.0 * math.pi * float(rng.random())
    depth = START_DEPTH[0] + (START_DEPTH[1] - START_DEPTH[0]) * float(rng.random())
    offset = START_OFFSET * (2.0 * float(rng.random()) - 1.0)
    axis = np.array([math.cos(angle), math.sin(angle)])
    across = np.array([-axis[1], axis[0]])
    centre = np.asarray(goal) + dist * axis
    half = r + 0.5 * gap  # half the centre distance
    pair = [centre + half * across, centre - half * across]
    inflated = r + rr
    lateral = abs(offset) * half
    height = math.sqrt(max(d + inflated**2 - (half - lateral) ** 2, 0.0)) + depth
    start = centre + height * axis + offset * half * across
    (x0, y0), (x1, y1) = spec.arena
    inside = all(x0 + r <= c[0] <= x1 - r and y0 + r <= c[1] <= y1 - r for c in pair)
    margin = WALL_MARGIN + rr
    if not inside or not (x0 + margin <= start[0] <= x1 - margin and y0 + margin <= start[1] <= y1 - margin):
        return None
    zone = math.sqrt(d + inflated**2)
    kept = []
    for cx, cy, ro in zip(drawn.cx[0].tolist(), drawn.cy[0].tolist(), drawn.radius[0].tolist()):
        z = math.sqrt(d + (ro + rr) ** 2)
        c = np.array([cx, cy])
        if min(float(np.linalg.norm(c - p)) for p in pair) < z + zone:
            continue  # its zone meets the pair's: the trap stays the pair's alone
        if float(np.sum((start - c) ** 2)) - (ro + rr) ** 2 < d:
            continue  # the start stays outside every zone, as the random suite's starts
        kept.append(Obstacle(center=(cx, cy), radius=ro))
    planted = tuple(Obstacle(center=(float(p[0]), float(p[1])), radius=r) for p in pair)
    try:
        return NavScene(
            goal=goal,
            start=(float(start[0]), float(start[1])),
            repulsion=spec.repulsion,
            obstacles=(*kept, *planted),
            robot_radius=rr,
            arena=spec.arena,
            name="trap",
        )
    except ValueError:  # the goal in the pair's zones, or the start outside the arena
        return None


def certify_trap(scene: NavScene, seed: int = 0, env_args: EnvArgs = ()) -> TrapCertificate | None:
    """The auditor's certificate of a candidate (conditions (a) to (c) of the module docstring), or None."""
    from rantzer_envs.audit import default_gain
    from rantzer_envs.audit.critical import find_critical_points
    from rantzer_envs.audit.flows import navigation_flow
    from rantzer_envs.audit.geometry import AuditGeometry
    from rantzer_envs.audit.spectrum import trap_spectrum
    from rantzer_envs.core.flow import FlowOutcome

    assert scene.start is not None
    k_p = default_gain(scene)
    geometry = AuditGeometry.of(scene)
    flow = navigation_flow(scene, k_p, np.array([scene.start]), dt=0.2, max_steps=3000, field=geometry.field)
    if int(flow.outcome[0]) != FlowOutcome.STALLED:
        return None
    if succeeds("analytic:paper", Episode("trap", 0, seed, scene, env_scene=scene), env_args):
        return None
    final = flow.final[0]
    minima = [c.q for c in find_critical_points(scene, k_p, geometry=geometry) if c.spurious_minimum]
    near = [q for q in minima if float(np.linalg.norm(np.asarray(q) - final)) <= MINIMUM_TOLERANCE]
    if not near:
        return None
    sup = float(trap_spectrum(scene, geometry=geometry).sup)
    if not (math.isfinite(sup) and sup > k_p):
        return None
    return TrapCertificate(paper_gain=k_p, minimum=near[0], safe_gain=sup)


def trap_episode(k: int, seed: int, env_args: EnvArgs = ()) -> Episode:
    """Episode ``k`` of the suite, reset seed ``seed``: its first certified candidate."""
    rng = np.random.default_rng([seed, TRAP_STREAM])
    for _ in range(MAX_CANDIDATES):
        scene = plant_trap(rng, env_args)
        if scene is None:
            continue
        cert = certify_trap(scene, seed, env_args)
        if cert is not None:
            return Episode("trap", k, seed, scene, env_scene=scene, safe_gain=cert.safe_gain)
    raise RuntimeError(f"trap suite, episode {k} (seed {seed}): no certified trap in {MAX_CANDIDATES} candidates")


def _episode_job(args: tuple[int, int, EnvArgs]) -> Episode:
    return trap_episode(*args)


def trap_suite(ctx: SuiteContext) -> tuple[Episode, ...]:
    """The ``trap`` suite of a context (``ctx.count(50)`` episodes, over ``ctx.workers`` processes)."""
    seeds = ctx.seeds(ctx.count(TRAP_EPISODES))
    return tuple(parallel_map(_episode_job, [(k, s, ctx.env_args) for k, s in enumerate(seeds)], ctx.workers))
