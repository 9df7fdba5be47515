"""The analytic policy of formation_v1 on seeded ``task="goal"`` episodes: collisions, successes, failure kinds.

Runs ``--episodes`` episodes at once in the batched env (row ``b`` plays the episode of seed ``--seed + b``:
``N`` robots, a new random shape, a random obstacle field per episode), each until its first ending, with
:class:`~rantzer_envs.policies.analytic_formation.AnalyticFormationV1Policy`. A failed episode (truncated at
``max_cycles``) is a **deadlock** when the goal potential ``sum_i |q_i - q* - c_i|^2 / 2`` decreased by less than
1% over its last ``--window`` steps (the team rests at a spurious minimum or creeps without progress), else a
**timeout** (still approaching). Prints one line per figure.

    python scripts/formation_v1_goal_analytic.py --episodes 100 --num-robots 6 --obstacles 20
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from rantzer_envs import formation_v1
from rantzer_envs.policies.analytic_formation import AnalyticFormationV1Policy


def run(episodes: int, num_robots: int, obstacles: int, seed: int, window: int) -> dict[str, object]:
    """Roll the episodes out; returns the counts and the per-episode outcome list."""
    env = formation_v1.batched_env(
        episodes, autoreset=False, formation="random", num_robots=num_robots, shape="random", task="goal",
        obstacles=obstacles,
    )  # fmt: skip
    policy = AnalyticFormationV1Policy.from_env(env)
    obs, _ = env.reset(seed=seed)
    done = np.zeros(episodes, dtype=bool)
    outcome = [""] * episodes
    collided = np.zeros(episodes, dtype=np.int64)
    history: list[np.ndarray] = []
    steps = np.zeros(episodes, dtype=np.int64)
    for _ in range(env.config.max_cycles):
        obs, _, term, trunc, info = env.step(policy(obs))
        collided += info["collision"].any(axis=1) & ~done
        steps += ~done
        err = env.positions - env.goals[:, None, :] - env.desired
        history.append(0.5 * np.einsum("bni,bni->b", err, err))
        history = history[-window:]
        for b in np.flatnonzero((term | trunc) & ~done):
            if info["is_success"][b]:
                outcome[b] = "success"
            else:
                start, end = history[0][b], history[-1][b]
                outcome[b] = "deadlock" if start - end < 0.01 * start else "timeout"
        done |= term | trunc
        if done.all():
            break
    counts = Counter(outcome)
    return {
        "k_f": policy.k_f,
        "k_g": policy.k_g,
        "max_cycles": env.config.max_cycles,
        "counts": counts,
        "collision_episodes": int(np.sum(collided > 0)),
        "collision_steps": int(collided.sum()),
        "mean_success_steps": float(np.mean([s for s, o in zip(steps, outcome) if o == "success"] or [0])),
        "outcomes": outcome,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--num-robots", type=int, default=6)
    parser.add_argument("--obstacles", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--window", type=int, default=500, help="steps over which a deadlock shows no progress")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    res = run(args.episodes, args.num_robots, args.obstacles, args.seed, args.window)
    counts = res["counts"]
    assert isinstance(counts, Counter)
    last = args.seed + args.episodes - 1
    print(f"episodes {args.episodes}  N={args.num_robots}  M={args.obstacles}  seeds {args.seed}..{last}")
    print(f"k_f {res['k_f']:.4g}  k_g {res['k_g']:.4g}  max_cycles {res['max_cycles']}")
    print(f"collisions: {res['collision_episodes']} episodes, {res['collision_steps']} robot-steps")
    print(f"success {counts['success']}  deadlock {counts['deadlock']}  timeout {counts['timeout']}")
    failed = [b + args.seed for b, o in enumerate(res["outcomes"]) if o != "success"]  # type: ignore[arg-type]
    print(f"failed seeds {failed}  mean steps to success {res['mean_success_steps']:.0f}")
    print(f"wall time {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
