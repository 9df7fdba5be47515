"""Cost of recording a Minari dataset: ``rantzer_envs.datasets.record_dataset`` against the same rollout unrecorded.

Both sides step the same episodes (the random suite from seed 0, as many as reach ``--steps`` env steps) with
the same policy actor and the same loop (``rantzer_envs.datasets.recording.run_episode``), in one process;
the recorded side wraps the env in ``minari.DataCollector`` and also writes the dataset to disk. A first,
untimed pass fixes the episode count and warms the per-scene gain caches for both.

    python scripts/bench_datasets.py                      # 10^5 steps of analytic:paper
    python scripts/bench_datasets.py --policy analytic:safe --env-id RantzerNav-v0
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path


def _folder_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def main(argv: list[str] | None = None) -> int:
    import rantzer_envs  # noqa: F401  (registers the envs)
    from rantzer_envs.datasets import DEFAULT_ENV_ID, record_dataset
    from rantzer_envs.datasets.bench_adapter import resolve_bench
    from rantzer_envs.datasets.recording import make_envs, run_episode

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="analytic:paper", help="policy spec (default analytic:paper)")
    parser.add_argument("--steps", type=int, default=100_000, help="env steps to record (default 100000)")
    parser.add_argument("--env-id", default=DEFAULT_ENV_ID, help=f"default {DEFAULT_ENV_ID}")
    parser.add_argument("--max-ratio", type=float, default=3.0, help="exit 1 when the ratio exceeds it")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps={args.steps}: must be >= 1")

    # untimed: how many episodes reach --steps, with every scene's gain computed once
    plan = resolve_bench(args.policy, "random", args.steps, 0)  # every episode is at least a step
    env, _ = make_envs(args.env_id)
    episodes = total = 0
    while total < args.steps:
        total += run_episode(env, None, plan, episodes).steps
        episodes += 1

    t0 = time.perf_counter()
    plan = resolve_bench(args.policy, "random", episodes, 0)
    env, _ = make_envs(args.env_id)
    plain_steps = sum(run_episode(env, None, plan, k).steps for k in range(episodes))
    plain = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as root:
        t0 = time.perf_counter()
        dataset = record_dataset(args.policy, "random", episodes, seed=0, out=root, env_id=args.env_id)
        recorded = time.perf_counter() - t0
        size = _folder_bytes(Path(root))
        recorded_steps = int(dataset.total_steps)
    if recorded_steps != plain_steps:
        print(f"error: recorded {recorded_steps} steps, the plain rollout {plain_steps}", file=sys.stderr)
        return 1
    ratio = recorded / plain
    report = {
        "policy": args.policy,
        "env_id": args.env_id,
        "episodes": episodes,
        "steps": plain_steps,
        "plain_s": round(plain, 3),
        "recorded_s": round(recorded, 3),
        "plain_steps_per_s": round(plain_steps / plain),
        "recorded_steps_per_s": round(recorded_steps / recorded),
        "ratio_recorded_over_plain": round(ratio, 3),
        "dataset_bytes": size,
    }
    print(json.dumps(report, indent=1))
    return 0 if ratio <= args.max_ratio else 1


if __name__ == "__main__":
    sys.exit(main())
