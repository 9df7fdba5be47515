"""The compiled (numba) step of the batched RantzerNav-v1 gives the numpy step's results, bit for bit.

Both envs are built alike but for ``kernels``; seeded rollouts with random, extreme and obstacle-seeking
actions (collisions), auto-resets, truncation, ``reset_mask`` and scene switches must give equal
observations, rewards, flags and infos (``np.array_equal``: the same floats, not close ones).
"""

from __future__ import annotations

import dataclasses
import pickle
from typing import Any

import numpy as np
import pytest

from rantzer_envs.envs.nav import fast_kernels, vector_fast, vector_motion
from rantzer_envs.envs.nav.single import SCAN_LIMIT
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.scenes.presets import FIG1_REPULSION, nav_scene
from rantzer_envs.scenes.spatial import ObstacleIndex
from rantzer_envs.world.candidates import SlotCandidates


def lattice(n_side: int, seed: int = 0) -> NavScene:
    """``n_side^2`` jittered discs on a lattice of spacing 2.2 (disjoint), no start (random starts)."""
    rng = np.random.default_rng(seed)
    g = (np.arange(n_side) - (n_side - 1) / 2) * 2.2
    c = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + rng.uniform(-0.3, 0.3, (n_side * n_side, 2))
    r = rng.uniform(0.3, 0.5, n_side * n_side)
    goal = (1.1, 1.1) if n_side % 2 == 0 else (0.0, 0.0)
    keep = np.hypot(c[:, 0] - goal[0], c[:, 1] - goal[1]) > 2.5
    obstacles = tuple(Obstacle(center=(float(x), float(y)), radius=float(q)) for (x, y), q in zip(c[keep], r[keep]))
    half = n_side * 1.1
    return NavScene(goal=goal, repulsion=FIG1_REPULSION, obstacles=obstacles, arena=((-half, -half), (half, half)))


def pair(num_envs: int, **kwargs: Any) -> tuple[RantzerNavVectorEnv, RantzerNavVectorEnv]:
    kwargs.setdefault("version", 1)
    kwargs.setdefault("max_episode_steps", 60)
    fast = RantzerNavVectorEnv(num_envs, kernels="numba", **kwargs)
    slow = RantzerNavVectorEnv(num_envs, kernels="numpy", **kwargs)
    assert fast.kernels == "numba" and slow.kernels == "numpy"
    return fast, slow


def assert_same(a: Any, b: Any, where: str = "") -> None:
    """Equal results: arrays with equal values (and dtypes), dicts key by key, recursively."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for j, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{j}]")
    else:
        x, y = np.asarray(a), np.asarray(b)
        assert x.dtype == y.dtype, where
        np.testing.assert_array_equal(x, y, err_msg=where)


def actions_for(t: int, obs: np.ndarray, env: RantzerNavVectorEnv, rng: np.random.Generator) -> np.ndarray:
    """Random, extreme (saturated), zero and obstacle-seeking actions (the last ones collide)."""
    n = obs.shape[0]
    if t % 3 == 1:
        return env.layout.decode(obs)["obstacle_offset"][:, 0].astype(np.float32) * 10.0
    a = rng.uniform(-1.5, 1.5, (n, 2)).astype(np.float32)
    if t % 7 == 0:
        a[0] = [1e6, -1e6]
        a[1] = 0.0
    return a


def rollout_equal(
    fast: RantzerNavVectorEnv, slow: RantzerNavVectorEnv, steps: int, seed: int, masks: bool = True
) -> tuple[int, int]:
    """Step both alike; every result equal. Returns (episodes ended, collisions)."""
    first = fast.reset(seed=seed)
    assert_same(first, slow.reset(seed=seed), "reset")
    obs = first[0]
    rng = np.random.default_rng(seed)
    ended = collisions = 0
    for t in range(steps):
        if masks and t % 40 == 39:  # some rows reset by the caller
            mask = rng.random(fast.num_envs) < 0.3
            out = fast.reset(options={"reset_mask": mask}), slow.reset(options={"reset_mask": mask})
            assert_same(*out, f"reset_mask at {t}")
            obs = out[0][0]
        a = actions_for(t, obs, fast, rng)
        r1, r2 = fast.step(a), slow.step(a)
        assert_same(r1, r2, f"step {t}")
        np.testing.assert_array_equal(fast.positions, slow.positions)
        obs = r1[0]
        ended += int(np.sum(r1[2] | r1[3]))
        collisions += int(np.sum(r1[4]["collision"]))
    return ended, collisions


CASES = [
    {},
    {"random_scenes": {"robot_radius": 0.2, "narrow_gap_prob": 0.8}, "max_obstacles": 3},
    {"random_scenes": {"num_obstacles": 14, "half_size": 4.0}, "max_obstacles": 4},
    {"random_scenes": {"num_obstacles": 0}},  # no disc slots at all: walls only
    {"scene": "gap-trap"},
    {"scene": "paper-fig1-narrow", "dt": 0.3, "v_max": 2.0},
    {"scene": dataclasses.replace(nav_scene("gap-trap"), start=None), "max_episode_steps": None},
    {"scene": lattice(8)},  # a shared index (more than SCAN_LIMIT obstacles): candidates regathered
    {"progress_metric": "geodesic", "max_episode_steps": 30},
    {"report_gains": ("paper",), "max_episode_steps": 25},
]


@pytest.mark.parametrize("kwargs", CASES, ids=range(len(CASES)))
def test_compiled_step_equals_numpy_step(kwargs: dict) -> None:
    fast, slow = pair(12, **kwargs)
    ended, collisions = rollout_equal(fast, slow, steps=160, seed=3)
    d = fast.rows._discs  # the compiled sweep squares the radii itself: the tables' r2 must be exactly that
    np.testing.assert_array_equal(d.r2, d.radius * d.radius)
    assert collisions > 0  # the contact rule and the collision terms were exercised
    if kwargs.get("max_episode_steps", 60) is not None:
        assert ended > 0  # and the auto-reset


def test_the_shared_index_case_uses_the_index() -> None:
    scene = lattice(8)
    assert len(scene.obstacles) > SCAN_LIMIT
    fast, _ = pair(2, scene=scene)
    fast.reset(seed=0)
    assert fast.rows._slots_of is not None and isinstance(fast.stepper, vector_fast.CompiledStep)


def test_scene_switches_and_extreme_actions_agree() -> None:
    big = lattice(7)  # built with the largest scene (it fixes the observation bound)
    fast, slow = pair(10, scene=big, sensing_range=1.5, max_episode_steps=15)
    rng = np.random.default_rng(0)
    gap_trap = dataclasses.replace(nav_scene("gap-trap"), start=None)
    for options in (None, {"scene": None}, {"scene": gap_trap}, {"scene": "paper-fig1"}, {"scene": big}):
        seed = 9 if options is None else None
        out = fast.reset(seed=seed, options=options)
        assert_same(out, slow.reset(seed=seed, options=options), f"reset {options}")
        obs = out[0]
        for t in range(30):
            a = actions_for(t, obs, fast, rng) if t % 3 == 1 else rng.normal(0, 100, (10, 2))
            r1, r2 = fast.step(a), slow.step(a)
            assert_same(r1, r2, f"{options} step {t}")
            obs = r1[0]


@pytest.mark.parametrize("shared", [False, True])
def test_rows_that_would_end_inside_stay_put_alike(monkeypatch: pytest.MonkeyPatch, shared: bool) -> None:
    """With the sweep switched off in both (motions end inside discs), the rows that stay put and all the
    results agree (per-row slots, and the shared index whose candidates are regathered for those rows)."""
    real = fast_kernels.sweep_rows

    def no_sweep(q, actions, step_len, cx, cy, radius, lo, hi, *rest):  # type: ignore[no-untyped-def]
        far = np.full_like(cx, 1e18)
        return real(q, actions, step_len, far, far, radius * 0, lo - 1e9, hi + 1e9, *rest)

    monkeypatch.setattr(fast_kernels, "sweep_rows", no_sweep)
    monkeypatch.setattr(vector_motion, "sweep_geometry", lambda q, *args: np.ones(q.shape[0]))
    scene = lattice(7) if shared else lattice(4)
    fast, slow = pair(16, scene=scene)
    assert_same(fast.reset(seed=0), slow.reset(seed=0))
    assert (fast.rows._slots_of is not None) == shared
    rng = np.random.default_rng(0)
    stayed = 0
    for t in range(60):
        before = fast.positions
        a = rng.uniform(-1.0, 1.0, (16, 2)) * 10.0
        r1, r2 = fast.step(a), slow.step(a)
        assert_same(r1, r2, f"step {t}")
        hit = r1[4]["collision"]
        stayed += int(hit.sum())
        np.testing.assert_array_equal(fast.positions[hit], before[hit])
        assert np.all(r1[4]["clearance"] > 0.0)
    assert stayed > 0


def test_too_many_active_zones_raise_the_same_error() -> None:
    """A row whose active zones need more than K table rows: both paths raise the same ValueError."""
    messages = []
    for kernels in ("numba", "numpy"):
        env = RantzerNavVectorEnv(3, version=1, max_obstacles=3, kernels=kernels)
        env.reset(seed=0)
        d = float(env.rows._d[0])
        x, y = (float(v) for v in env.rows._q[1])
        ob = env.rows._ob
        # four discs just clear of robot 1, each zone (beta = |q - c|^2 - R^2 < d) holding it
        for j, (ux, uy) in enumerate([(1, 0), (-1, 0), (0, 1), (0, -1)]):
            radius = float(ob.radius[j, 1])
            gap = 0.5 * (np.sqrt(radius * radius + d) - radius)
            ob.cx[j, 1] = x + ux * (radius + gap)
            ob.cy[j, 1] = y + uy * (radius + gap)
        env.rows._geo = vector_motion.geometry(env.rows._q, env.rows._discs)
        with pytest.raises(ValueError, match=r"max_obstacles=3: \d+ obstacles are within the sensing range") as err:
            env.step(np.zeros((3, 2), np.float32))
        messages.append(str(err.value))
    assert messages[0] == messages[1]


def test_bad_actions_raise_before_anything_moves() -> None:
    env = RantzerNavVectorEnv(3, version=1, kernels="numba")
    env.reset(seed=0)
    q = env.positions
    a = np.zeros((3, 2))
    a[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions: rows \[2\] are not finite"):
        env.step(a)
    with pytest.raises(ValueError, match=r"actions: must have shape \(3, 2\)"):
        env.step(np.zeros((2, 2)))
    np.testing.assert_array_equal(env.positions, q)


@pytest.mark.parametrize("scene", [None, "no-start"])
def test_pickled_compiled_env_continues_identically(scene: str | None) -> None:
    fixed = None if scene is None else dataclasses.replace(nav_scene("gap-trap"), start=None)  # random starts
    env = RantzerNavVectorEnv(6, scene=fixed, version=1, max_episode_steps=20, kernels="numba")
    env.reset(seed=1)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.kernels == "numba" and clone.rows._fast is fast_kernels and clone.stepper._fast is fast_kernels
    rng = np.random.default_rng(2)
    for t in range(50):
        a = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
        assert_same(env.step(a), clone.step(a), f"step {t}")


def test_unpickled_where_numba_is_missing_the_env_continues_on_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from rantzer_envs.envs import nav

    env = RantzerNavVectorEnv(6, version=1, max_episode_steps=20, kernels="numba")
    env.reset(seed=4)
    data = pickle.dumps(env)
    monkeypatch.setattr(vector_fast, "compiled_kernels", lambda: None)
    monkeypatch.delattr(nav, "fast_kernels")
    monkeypatch.setitem(sys.modules, "rantzer_envs.envs.nav.fast_kernels", None)  # its import fails
    clone = pickle.loads(data)
    assert clone.kernels == "numpy" and clone.rows._fast is None and type(clone.stepper) is vector_motion.NumpyStep
    rng = np.random.default_rng(5)
    for t in range(50):
        a = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
        assert_same(env.step(a), clone.step(a), f"step {t}")


# -- the kernels argument ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", ["cuda", "", None, 1, "NUMBA"])
def test_bad_kernels_name_the_field(bad: object) -> None:
    with pytest.raises(ValueError, match=r"kernels=.*: must be one of \('auto', 'numba', 'numpy'\)"):
        RantzerNavVectorEnv(2, version=1, kernels=bad)  # type: ignore[arg-type]


def test_numba_where_it_does_not_apply_is_rejected_and_auto_falls_back() -> None:
    with pytest.raises(ValueError, match=r"kernels='numba': the compiled step covers version 1 in table mode"):
        RantzerNavVectorEnv(2, version=0, kernels="numba")
    with pytest.raises(ValueError, match=r"kernels='numba': .*observation_mode='lidar'"):
        RantzerNavVectorEnv(2, version=1, observation_mode="lidar", kernels="numba")
    assert RantzerNavVectorEnv(2, version=0).kernels == "numpy"
    assert RantzerNavVectorEnv(2, version=1, observation_mode="lidar").kernels == "numpy"
    assert RantzerNavVectorEnv(2, version=1).kernels == "numba"  # auto, numba installed


def test_without_numba_auto_is_numpy_and_numba_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(vector_fast, "compiled_kernels", lambda: None)
    with pytest.raises(ValueError, match=r"kernels='numba': numba is not installed.*pip install rantzer_envs\[fast\]"):
        RantzerNavVectorEnv(2, version=1, kernels="numba")
    env = RantzerNavVectorEnv(2, version=1)
    assert env.kernels == "numpy" and env.rows._fast is None
    env.reset(seed=0)
    env.step(np.zeros((2, 2), np.float32))


# -- the compiled helpers against their numpy twins ----------------------------------------------------------------
def test_compiled_slot_update_equals_the_numpy_one() -> None:
    scene = lattice(9)
    index = ObstacleIndex(scene.centers, scene.inflated_radii, 1.0)
    a, b = SlotCandidates(index, 50), SlotCandidates(index, 50)
    rng = np.random.default_rng(0)
    q = rng.uniform(-12, 12, (50, 2))
    q[0] = [1e3, 0.0]  # off the grid: the empty cell
    for _ in range(20):
        a.update(q, fast=fast_kernels)
        b.update(q)
        np.testing.assert_array_equal(a.cells, b.cells)
        np.testing.assert_array_equal(a.data, b.data)
        q = q + rng.normal(0, 0.4, q.shape)
