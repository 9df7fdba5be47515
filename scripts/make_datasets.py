"""Record the project's Minari datasets: the analytic experts and a random policy on the random suite.

    python scripts/make_datasets.py                         # into rantzer-out/datasets (a Minari datasets root)
    python scripts/make_datasets.py --episodes 500 --policy analytic:paper --env-id RantzerNav-v0

Each dataset is ``rantzer/nav-random/<policy>-v0`` under ``--out``; read one back with
``MINARI_DATASETS_PATH=OUT`` and ``minari.load_dataset(id)``. Seeds start at ``--seed`` (default 0) and must be
training seeds (the benchmark evaluates on seeds >= 1_000_000; others are refused). The datasets are
generated, not committed. ``--action-noise SIGMA`` records with perturbed actions and the policy's own as
labels (``rantzer_envs.datasets.noise``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

DEFAULT_POLICIES = ("analytic:safe", "analytic:paper", "random")


def _megabytes(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6


def main(argv: list[str] | None = None) -> int:
    import rantzer_envs  # noqa: F401  (registers the envs)
    from rantzer_envs.datasets import DEFAULT_ENV_ID, default_dataset_id, record_dataset

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="rantzer-out/datasets", help="Minari datasets root")
    parser.add_argument("--policy", action="append", help=f"repeatable (default {', '.join(DEFAULT_POLICIES)})")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per dataset (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--env-id", default=DEFAULT_ENV_ID, help=f"default {DEFAULT_ENV_ID}")
    parser.add_argument("--observation", choices=("table", "lidar"), default="table")
    parser.add_argument("--action-noise", type=float, default=0.0, help="noise injection std (default 0)")
    parser.add_argument("--dataset-version", type=int, default=0, help="the N of the ids' -vN (default 0)")
    args = parser.parse_args(argv)
    for policy in args.policy or DEFAULT_POLICIES:
        t0 = time.perf_counter()
        try:
            dataset = record_dataset(
                policy,
                "random",
                args.episodes,
                seed=args.seed,
                out=args.out,
                env_id=args.env_id,
                observation=args.observation,
                action_noise=args.action_noise,
                dataset_id=default_dataset_id("random", policy, args.dataset_version),
            )
        except (ValueError, ImportError) as exc:
            print(f"make_datasets: error: {exc}", file=sys.stderr)
            return 2
        info = dataset.storage.metadata["rantzer"]
        path = Path(dataset.storage.data_path).parent
        outcomes = {k: info["outcomes"].count(k) for k in ("success", "collision", "timeout")}
        print(
            f"{dataset.storage.metadata['dataset_id']}: {dataset.total_episodes} episodes, {dataset.total_steps} "
            f"steps, {outcomes}, {_megabytes(path):.1f} MB, {time.perf_counter() - t0:.0f} s -> {path}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
