"""Batched vs one-env-at-a-time speed of ``rantzer bench`` (target: >= 20x).

Runs the same ``--episodes`` random-suite episodes of ``analytic:paper`` twice in this process: through the
batched path (rows of ``RantzerNavVectorEnv``, the vectorised analytic actor) and stepped one single
``RantzerNavEnv`` at a time (the policy's own ``predict``). Prints wall times, env steps per second, the
ratio and whether the per-episode outcomes agree.

Usage: ``python scripts/bench_speed.py [--episodes 1000] [--seed 0] [--policy analytic:paper]``.
"""

from __future__ import annotations

import argparse
import sys
import time

from rantzer_envs.bench import Episode, EpisodeResult, PolicySpec, nav_gain, parse_policy, play, random_suite
from rantzer_envs.seeding import evaluation_seed


def _timed(spec: PolicySpec, episodes: tuple[Episode, ...], batched: bool) -> tuple[tuple[EpisodeResult, ...], float]:
    t0 = time.perf_counter()
    results = play(spec, episodes, batched=batched, chunk=len(episodes))
    return results, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="scripts/bench_speed.py", description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed (>= 0)")
    parser.add_argument("--policy", default="analytic:paper")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    episodes = random_suite(args.episodes, args.seed)
    t_suite = time.perf_counter() - t0
    spec = parse_policy(args.policy)
    t0 = time.perf_counter()
    for e in episodes:  # the per-scene gains (M m1) are cached per process: compute them before timing
        nav_gain(spec, e)
    t_gains = time.perf_counter() - t0
    batched, t_batched = _timed(spec, episodes, True)
    single, t_single = _timed(spec, episodes, False)
    steps = sum(r.steps for r in single)
    agree = sum(a.outcome == b.outcome for a, b in zip(batched, single))
    outcomes: dict[str, int] = {}
    for r in batched:
        outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
    print(
        f"{args.episodes} episodes of {spec.text}, random suite (reset seeds {evaluation_seed(args.seed)}..), "
        f"{steps} env steps"
    )
    print(f"  suite construction        {t_suite:8.2f} s")
    print(f"  per-scene gains (cached)  {t_gains:8.2f} s")
    print(f"  batched (1 vector env)    {t_batched:8.2f} s   {steps / t_batched:12.0f} episode-steps/s")
    print(f"  one env at a time         {t_single:8.2f} s   {steps / t_single:12.0f} episode-steps/s")
    print(f"  ratio                     {t_single / t_batched:8.1f} x   (target >= 20x)")
    print(f"  outcomes agree            {agree}/{args.episodes}   batched outcomes {outcomes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
