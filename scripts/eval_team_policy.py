"""Seeded evaluation of the formation_v1 team policy against controller (8), on formation suites of its own.

The bench's formation suites (``rantzer bench --env formation``) are the reference; until they run formation_v1
policies this script plays suites of the same definitions on ``formation_v1`` with the policy's ``obs_kwargs``,
episode ``i`` of suite seed ``s`` seeded ``1_000_000 + s * 10_000 + i`` (seed 0: the evaluation seeds
``1_000_000 + i``), every policy on the same episodes (paired):

* ``random``: random shapes and graphs (``shape="random"``) of ``--n`` robots, random starts (the env's own);
* ``passage``: ``task="goal"``, random shapes of ``N = 4 + i mod 5`` robots through a random obstacle field
  (16 discs, a quarter placed next to an earlier one with a narrow gap) to a random goal;
* ``gap``: ``task="goal"``, random shapes of ``N = 4 + i mod 5`` robots: a wall of touching discs across the arena
  at ``x = 0`` with one gap (surface to surface 1.0 to 2.0 length units, centre ``|y| <= 2``); the goal on the
  right, the start (the env's own draw) on the left;
* ``swap``: random shapes of ``N = 4 + i mod 5`` robots started at the point reflection of the shape (every robot
  must cross the team; jittered by 0.01 so that no two starts coincide with the reflection's symmetry);
* ``dense``: random shapes of ``N = 4 + i mod 5`` robots whose nearest pair lies ``f`` repulsion zones apart,
  ``f`` uniform in [1.05, 1.5] (seeds 10_000 + i: never a training shape), random starts;
* ``trap``: the presets ``trap-square`` and ``trap-random7`` (alternating; certified spurious minima of controller
  (8) at the paper gain, docs/theory.md "Formations"), random starts.

Outcomes per episode: ``collision`` (some robot was held back by a contact at some step), else ``success``, else
``stalled`` (no robot moved more than ``0.01 L`` over the last 100 steps) or ``timeout``. Also the steps to
success and the final largest edge error (in ``L``). Rates carry Wilson 95% intervals; the learned policy and the
analytic one (``k_f`` 1.1 x bound (11), the env's ``goal_gain``) are compared by an exact McNemar test on success.

    python scripts/eval_team_policy.py --suite random --n 16 --episodes 200 --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs import formation_v1
from rantzer_envs.bench.metrics import mcnemar, wilson_interval
from rantzer_envs.envs.formation.v1.engine import FormationBatch
from rantzer_envs.policies.analytic_formation import AnalyticFormationV1Policy
from rantzer_envs.scenes.formations import ZONE_RADIUS, from_positions, random_formation

SUITES = ("random", "passage", "gap", "swap", "dense", "trap")
EVAL_BASE = 1_000_000
#: Steps over which a team that moved less than ``STALL_MOVE L`` counts as stalled.
STALL_WINDOW = 100
STALL_MOVE = 0.01


def episode_seed(suite_seed: int, i: int) -> int:
    return EVAL_BASE + suite_seed * 10_000 + i


def dense_shape(n: int, factor: float, seed: int) -> Any:
    base = random_formation(n, seed)
    pos = np.array(base.desired)
    diff = pos[:, None, :] - pos[None, :, :]
    dist = np.sqrt((diff**2).sum(-1)) + np.eye(n) * 1e9
    return from_positions("dense", pos * factor * ZONE_RADIUS / dist.min(), [tuple(e) for e in base.edges])


def gap_scene(rng: np.random.Generator, half: float = 6.0) -> tuple[dict[str, Any], tuple[float, float]]:
    """A wall of touching discs (radius 0.3) at ``x = 0`` with one gap; the goal at ``x = 3.5``."""
    width = rng.uniform(1.0, 2.0)
    centre = rng.uniform(-2.0, 2.0)
    radius = 0.3
    obstacles = []
    y = -half + radius
    while y < half:
        if abs(y - centre) > width / 2 + radius:
            obstacles.append({"center": [0.0, float(y)], "radius": radius})
        y += 2 * radius
    scene = {"arena": [[-half, -half], [half, half]], "obstacles": obstacles}
    goal = (3.5, float(rng.uniform(-2.0, 2.0)))
    return scene, goal


def episodes(suite: str, count: int, n: int, suite_seed: int, obs_kwargs: dict[str, Any]) -> list[dict[str, Any]]:
    """Each episode: ``kwargs`` (formation_v1), ``seed``, ``start`` (or None) of the suite (module docstring)."""
    out = []
    for i in range(count):
        seed = episode_seed(suite_seed, i)
        rng = np.random.default_rng(seed)
        size = 4 + i % 5
        start = None
        if suite == "random":
            kw = {"shape": "random", "num_robots": n}
        elif suite == "passage":
            field = {"num_obstacles": 16, "narrow_gap_prob": 0.25}
            kw = {"shape": "random", "num_robots": size, "task": "goal", "obstacles": field}
        elif suite == "gap":
            scene, goal = gap_scene(rng)
            kw = {"shape": "random", "num_robots": size, "task": "goal", "scene": scene, "goal": goal}
        elif suite == "swap":
            kw = {"shape": "random", "num_robots": size}
        elif suite == "dense":
            kw = {"formation": dense_shape(size, float(rng.uniform(1.05, 1.5)), 10_000 + i), "start": "random"}
        elif suite == "trap":
            kw = {"formation": ("trap-square", "trap-random7")[i % 2], "start": "random"}
        else:
            raise ValueError(f"suite={suite!r}: must be one of {SUITES}")
        kw = {**kw, **obs_kwargs}
        if suite == "swap":
            probe = formation_v1.batched_env(1, autoreset=False, **kw)
            probe.reset(seed=seed)
            desired = probe.desired[0]
            start = -desired + rng.uniform(-0.01, 0.01, desired.shape)
        out.append({"kwargs": kw, "seed": seed, "start": start})
    return out


def left_start_seed(kw: dict[str, Any], seed: int) -> int:
    """The first reset seed from ``seed`` on (steps of 100_000) whose drawn start centroid lies left of ``x = 0``."""
    env = formation_v1.batched_env(1, autoreset=False, **kw)
    for k in range(50):
        env.reset(seed=seed + 100_000 * k)
        if env.positions[0].mean(axis=0)[0] < -1.0:
            return seed + 100_000 * k
    return seed


def play(eps: list[dict[str, Any]], policy: Any, suite: str) -> list[dict[str, Any]]:
    """Run every episode to its end (one B = 1 engine each, stepped together; one policy call per step)."""
    engines: list[FormationBatch] = []
    obs = []
    for ep in eps:
        env = formation_v1.batched_env(1, autoreset=False, **ep["kwargs"])
        seed = left_start_seed(ep["kwargs"], ep["seed"]) if suite == "gap" else ep["seed"]
        options = None if ep["start"] is None else {"start": ep["start"]}
        o, _ = env.reset(seed=seed, options=options)
        engines.append(env)
        obs.append(o[0])
    m = len(engines)
    running = np.ones(m, dtype=bool)
    touched = np.zeros(m, dtype=bool)
    success = np.zeros(m, dtype=bool)
    steps = np.zeros(m, dtype=np.int64)
    errors = np.full(m, np.nan)
    moved = np.zeros(m)
    history: list[list[np.ndarray]] = [[] for _ in range(m)]
    failed: list[str | None] = [None] * m
    while running.any():
        idx = np.flatnonzero(running)
        batch = np.concatenate([obs[k] for k in idx], axis=0)
        actions = policy(batch)
        at = 0
        for k in idx:
            env = engines[k]
            n = env.num_agents
            a = actions[at : at + n]
            at += n
            try:
                o, _, term, trunc, info = env.step(a[None])
            except ValueError as err:  # a robot senses more active robots than max_sensed: the episode fails
                failed[k] = str(err).splitlines()[0]
                running[k] = False
                continue
            obs[k] = o[0]
            steps[k] += 1
            touched[k] |= bool(info["collision"][0].any())
            q = env.positions[0]
            history[k].append(q)
            if len(history[k]) > STALL_WINDOW + 1:
                history[k].pop(0)
            if term[0] or trunc[0]:
                success[k] = bool(info["is_success"][0])
                running[k] = False
                err = env.layout.decode(o[0])
                e = np.where(err["neighbour_valid"][..., None], err["errors"], 0.0)
                errors[k] = float(np.sqrt((e**2).sum(-1)).max()) / env.config.length_scale
                h = history[k]
                moved[k] = float(np.sqrt(((h[-1] - h[0]) ** 2).sum(-1)).max()) / env.config.length_scale
    results = []
    for k in range(m):
        if failed[k] is not None:
            outcome = "error"
        elif touched[k]:
            outcome = "collision"
        elif success[k]:
            outcome = "success"
        elif moved[k] < STALL_MOVE:
            outcome = "stalled"
        else:
            outcome = "timeout"
        results.append(
            {
                "outcome": outcome,
                "steps": int(steps[k]),
                "final_error": errors[k],
                "num_robots": engines[k].num_agents,
                "error": failed[k],
            }
        )
    return results


def summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(results)
    out: dict[str, Any] = {"episodes": n}
    for name in ("success", "collision", "stalled", "timeout", "error"):
        k = sum(r["outcome"] == name for r in results)
        lo, hi = wilson_interval(k, n)
        out[f"{name}_rate"] = {"value": k / n, "ci95_wilson": [round(lo, 4), round(hi, 4)], "count": k}
    steps = [r["steps"] for r in results if r["outcome"] == "success"]
    out["time_to_form_steps"] = {"mean": float(np.mean(steps)) if steps else math.nan, "n": len(steps)}
    out["final_error_L_median"] = float(np.nanmedian([r["final_error"] for r in results]))
    return out


class Learned:
    def __init__(self, path: Path) -> None:
        from stable_baselines3 import PPO

        self.model = PPO.load(str(path), device="cpu")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(a)


def play_per_episode_analytic(eps: list[dict[str, Any]], suite: str) -> list[dict[str, Any]]:
    """Controller (8) at 1.1 x bound (11), one policy per episode (a random shape's graph sets the gain)."""
    results = []
    for ep in eps:
        env = formation_v1.batched_env(1, autoreset=False, **ep["kwargs"])
        pol = AnalyticFormationV1Policy.from_env(env)
        results.extend(play([ep], lambda o, p=pol: p(o), suite))
    return results


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", type=Path, default=Path("baselines/models/ppo-formation-v1.zip"))
    p.add_argument("--suite", choices=SUITES, required=True)
    p.add_argument("--n", type=int, default=16, help="team size of the random suite")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0, help="suite seed (0: episode i seeded 1_000_000 + i)")
    p.add_argument("--analytic", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    meta = json.loads(args.model.with_suffix(".json").read_text(encoding="utf-8"))
    obs_kwargs = dict(meta["obs_kwargs"])
    eps = episodes(args.suite, args.episodes, args.n, args.seed, obs_kwargs)
    t0 = time.perf_counter()
    learned = play(eps, Learned(args.model), args.suite)
    report: dict[str, Any] = {
        "suite": args.suite,
        "n": args.n if args.suite == "random" else "4..8",
        "episodes": args.episodes,
        "seeds": [eps[0]["seed"], eps[-1]["seed"]],
        "obs_kwargs": obs_kwargs,
        "learned": summary(learned),
        "learned_wall_s": round(time.perf_counter() - t0, 1),
    }
    if args.analytic:
        t1 = time.perf_counter()
        analytic = play_per_episode_analytic(eps, args.suite)
        report["analytic_paper"] = summary(analytic)
        report["analytic_wall_s"] = round(time.perf_counter() - t1, 1)
        both, a_only, b_only, neither, pv = mcnemar(
            [r["outcome"] == "success" for r in learned], [r["outcome"] == "success" for r in analytic]
        )
        report["mcnemar_success"] = {
            "both": both, "learned_only": a_only, "analytic_only": b_only, "neither": neither, "p_value": pv,
        }  # fmt: skip
        paired = [
            (a["steps"], b["steps"])
            for a, b in zip(learned, analytic)
            if a["outcome"] == "success" and b["outcome"] == "success"
        ]
        if paired:
            from scipy.stats import wilcoxon

            x = np.array(paired, dtype=float)
            diff = x[:, 0] - x[:, 1]
            pw = float(wilcoxon(diff).pvalue) if np.any(diff != 0) else 1.0
            report["time_to_form_paired"] = {
                "n": len(paired), "learned_mean": float(x[:, 0].mean()), "analytic_mean": float(x[:, 1].mean()),
                "wilcoxon_p": pw,
            }  # fmt: skip
    text = json.dumps(report, indent=2)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
