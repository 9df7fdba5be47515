"""``rantzer dataset``: record a policy spec on a suite into a Minari dataset (needs the ``datasets`` extra).

The dataset goes to ``OUT/<dataset id>/`` (``OUT`` is a Minari datasets root); read it back with
``MINARI_DATASETS_PATH=OUT`` and ``minari.load_dataset(ID)``. The default id is
``rantzer/nav-<suite>/<policy>-v0``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from rantzer_envs.cli_args import non_negative_int, positive_int
from rantzer_envs.datasets.bench_adapter import DATASET_SUITES
from rantzer_envs.datasets.extra import MissingExtraError
from rantzer_envs.datasets.recording import DEFAULT_ENV_ID, OBSERVATIONS

DEFAULT_EPISODES = 100


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``rantzer dataset``."""
    p.add_argument("--policy", required=True, metavar="SPEC", help="a rantzer bench policy spec, e.g. analytic:safe")
    p.add_argument("--suite", choices=DATASET_SUITES, default="random", help="default random")
    p.add_argument(
        "--episodes", type=positive_int, default=DEFAULT_EPISODES, metavar="N", help="random episodes (default 100)"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="Minari datasets root the dataset is written under")
    p.add_argument("--dataset-id", default=None, metavar="ID", help="default rantzer/nav-<suite>/<policy>-v0")
    p.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        metavar="S",
        help="first seed (default 0; random-suite seeds stay below 1000000, the evaluation seeds)",
    )
    p.add_argument("--env-id", default=DEFAULT_ENV_ID, metavar="ID", help=f"default {DEFAULT_ENV_ID}")
    p.add_argument("--observation", choices=OBSERVATIONS, default="table", help="default table")
    p.add_argument("--max-episode-steps", type=positive_int, default=None, metavar="T", help="default: the env's")
    p.add_argument(
        "--action-noise",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="step with actions + N(0, SIGMA^2) noise, the policy's own kept in infos expert_action (default 0)",
    )


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``dataset`` on the ``rantzer`` dispatcher; ``run`` is its ``func``."""
    p = subparsers.add_parser(
        "dataset",
        help="record a policy on a suite into a Minari dataset (offline RL / imitation data)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Record the dataset; ``ValueError`` on bad input (the dispatcher prints it on one line, exit 2)."""
    from rantzer_envs.datasets.recording import record_dataset

    try:
        dataset = record_dataset(
            args.policy,
            args.suite,
            args.episodes,
            seed=args.seed,
            dataset_id=args.dataset_id,
            out=args.out,
            env_id=args.env_id,
            observation=args.observation,
            max_episode_steps=args.max_episode_steps,
            action_noise=args.action_noise,
        )
    except MissingExtraError as exc:
        print(f"rantzer dataset: error: {exc}", file=sys.stderr)
        return 2
    meta = dataset.storage.metadata
    info = meta["rantzer"]
    print(
        f"{meta['dataset_id']}: {dataset.total_episodes} episodes, {dataset.total_steps} steps, "
        f"success {info['success_rate']:.1%} -> {dataset.storage.data_path.parent}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    """``rantzer dataset`` alone (``python -m rantzer_envs.datasets.cli``): errors are one line, exit 2."""
    from rantzer_envs.cli_args import run_standalone

    return run_standalone("rantzer dataset", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    sys.exit(main())
