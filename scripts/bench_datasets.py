"""Cost of recording a Minari dataset against stepping the same policy on the same episodes without recording.

One process, one loop (``rantzer_envs.datasets.recording.run_episode``), the random suite from seed 0 until
``--steps`` env steps. Per episode, the plain env and the ``minari.DataCollector`` (what ``record_dataset``
records with) run the episode back to back, so a busy machine slows both alike; before each pair, an untimed
reset binds the policy once (the per-scene gain is computed once and cached for both). The recorded time includes
writing the dataset (``save_dataset``: HDF5 and metadata).

    python scripts/bench_datasets.py                                  # 10^5 steps of analytic:paper
    python scripts/bench_datasets.py --steps 20000 --env-id RantzerNav-v0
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
    from rantzer_envs.datasets import DEFAULT_ENV_ID, datasets_root, default_dataset_id, require_minari
    from rantzer_envs.datasets.bench_adapter import resolve_bench
    from rantzer_envs.datasets.recording import make_envs, open_collector, run_episode, save_dataset

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="analytic:paper", help="policy spec (default analytic:paper)")
    parser.add_argument("--steps", type=int, default=100_000, help="env steps to record (default 100000)")
    parser.add_argument("--env-id", default=DEFAULT_ENV_ID, help=f"default {DEFAULT_ENV_ID}")
    parser.add_argument("--max-ratio", type=float, default=3.0, help="exit 1 when the ratio exceeds it")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps={args.steps}: must be >= 1")

    minari = require_minari()
    plan = resolve_bench(args.policy, "random", args.steps, 0)  # every episode is at least one step
    plain_env, _ = make_envs(args.env_id)
    with tempfile.TemporaryDirectory() as root, datasets_root(root):
        collector = open_collector(minari, make_envs(args.env_id)[0])
        plain = recorded = 0.0
        records = []
        steps = 0
        while steps < args.steps:
            k = len(records)
            planned = plan.episodes[k]
            plain_env.reset(seed=planned.seed, options=planned.options)
            plan.actor(planned, plain_env)  # untimed: the scene's gain, cached for both runs below
            t0 = time.perf_counter()
            plain_record = run_episode(plain_env, None, plan, k)
            t1 = time.perf_counter()
            records.append(run_episode(collector, None, plan, k))
            t2 = time.perf_counter()
            plain, recorded = plain + (t1 - t0), recorded + (t2 - t1)
            if records[-1] != plain_record:
                print(f"error: episode {k}: recorded {records[-1]}, plain {plain_record}", file=sys.stderr)
                return 1
            steps += plain_record.steps
        used = type(plan)(plan.policy, plan.policy_kind, plan.suite, plan.episodes[: len(records)], plan.actor)
        t0 = time.perf_counter()
        dataset = save_dataset(
            collector, used, default_dataset_id("random", plan.policy), args.env_id, "table", records
        )
        write = time.perf_counter() - t0
        collector.close()
        if int(dataset.total_steps) != steps:
            print(f"error: the dataset has {dataset.total_steps} steps, the rollout {steps}", file=sys.stderr)
            return 1
        size = _folder_bytes(Path(root))
    ratio = (recorded + write) / plain
    report = {
        "policy": args.policy,
        "env_id": args.env_id,
        "episodes": len(records),
        "steps": steps,
        "plain_s": round(plain, 3),
        "recorded_s": round(recorded, 3),
        "write_s": round(write, 3),
        "plain_steps_per_s": round(steps / plain),
        "recorded_steps_per_s": round(steps / (recorded + write)),
        "overhead_us_per_step": round(1e6 * (recorded + write - plain) / steps, 1),
        "ratio_recorded_over_plain": round(ratio, 3),
        "dataset_bytes": size,
    }
    print(json.dumps(report, indent=1))
    return 0 if ratio <= args.max_ratio else 1


if __name__ == "__main__":
    sys.exit(main())
