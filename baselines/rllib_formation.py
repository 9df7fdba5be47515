"""Train one shared PPO policy on the formation env with Ray RLlib (new API stack), e.g. across machines.

Needs the ``rllib`` extra in its own virtual environment (ray[rllib] pins gymnasium 1.2.2)::

    python -m venv .venv-rllib
    .venv-rllib/bin/pip install torch==2.13.0          # the CPU build, before ray
    .venv-rllib/bin/pip install -e ".[rllib]"
    .venv-rllib/bin/python baselines/rllib_formation.py --formation square --iterations 50

Every robot of ``formation_v1.parallel_env(formation=...)`` (``--env-version 0``: ``formation_v0``'s; wrapped in
RLlib's ``ParallelPettingZooEnv``) is mapped to the policy ``shared``. ``--obstacles M`` gives formation_v1 a
random field of ``M`` obstacles per episode. On a cluster, start Ray first (``ray start --head`` /
``--address``) and pass ``--address auto --env-runners K``. Prints one JSON line per iteration and a final summary line;
``--out`` saves an RLlib checkpoint.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

SHARED_POLICY = "shared"


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--formation", default="square", help="formation preset or file")
    p.add_argument("--env-version", type=int, choices=(0, 1), default=1, help="formation_v1 (default) or formation_v0")
    p.add_argument("--obstacles", type=int, default=None, help="formation_v1: random obstacles per episode")
    p.add_argument("--iterations", type=int, default=20, help="training iterations")
    p.add_argument("--seed", type=int, default=0, help="training seed, < 1_000_000")
    p.add_argument("--max-cycles", type=int, default=None, help="episode length limit (default: the env's)")
    p.add_argument("--env-runners", type=int, default=0, help="remote env runners (0: sample in the driver)")
    p.add_argument("--envs-per-runner", type=int, default=1)
    p.add_argument("--train-batch", type=int, default=4000, help="env steps per iteration")
    p.add_argument("--minibatch", type=int, default=500)
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--lr", type=float, default=3.0e-4)
    p.add_argument("--num-cpus", type=int, default=None, help="ray.init(num_cpus=...) for a local cluster")
    p.add_argument("--address", default=None, help="Ray cluster address (e.g. auto); default: start locally")
    p.add_argument("--out", type=Path, default=None, help="checkpoint directory")
    return p


def env_creator(config: dict[str, Any]) -> Any:
    """RLlib env factory: ``ParallelPettingZooEnv(formation_vK.parallel_env(**config))``, ``K`` the config's
    ``"version"`` (1 if absent; not passed to the env)."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from rantzer_envs import formation_v0, formation_v1

    kwargs = dict(config)
    module = formation_v0 if kwargs.pop("version", 1) == 0 else formation_v1
    return ParallelPettingZooEnv(module.parallel_env(**kwargs))


def shared_policy_mapping(agent_id: Any, episode: Any, **kwargs: Any) -> str:
    """Every agent -> the one shared policy."""
    return SHARED_POLICY


def reward_metric(result: dict[str, Any]) -> float:
    """Mean episode return of the iteration (NaN if no episode ended)."""
    runners = result.get("env_runners", {})
    value = runners.get("episode_return_mean", float("nan"))
    return float(value) if value is not None else float("nan")


def main(argv: list[str] | None = None) -> int:
    """Train ``--iterations`` iterations; exit 0 if the last reward metric is finite, else 1."""
    args = build_parser().parse_args(argv)
    if not 0 <= args.seed < 1_000_000:
        raise SystemExit(f"--seed={args.seed}: must be in [0, 1_000_000) (evaluation seeds are >= 1_000_000)")
    if args.iterations < 1:
        raise SystemExit(f"--iterations={args.iterations}: must be >= 1")
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    ray.init(address=args.address, num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    register_env("rantzer_formation", env_creator)
    env_config: dict[str, Any] = {"formation": args.formation, "version": args.env_version}
    if args.obstacles is not None:
        if args.env_version == 0:
            raise SystemExit("--obstacles: formation_v0 has no obstacles (use --env-version 1)")
        env_config["obstacles"] = args.obstacles
    if args.max_cycles is not None:
        env_config["max_cycles"] = args.max_cycles
    config = (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment("rantzer_formation", env_config=env_config)
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner)
        .multi_agent(policies={SHARED_POLICY}, policy_mapping_fn=shared_policy_mapping)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={SHARED_POLICY: RLModuleSpec()}))
        .training(
            train_batch_size_per_learner=args.train_batch,
            minibatch_size=args.minibatch,
            num_epochs=args.epochs,
            lr=args.lr,
        )
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    metric = float("nan")
    t0 = time.perf_counter()
    try:
        for it in range(1, args.iterations + 1):
            result = algo.train()
            metric = reward_metric(result)
            line = {
                "iteration": it,
                "episode_return_mean": metric,
                "env_steps": result.get("num_env_steps_sampled_lifetime"),
                "wall_s": round(time.perf_counter() - t0, 1),
            }
            print(json.dumps(line), flush=True)
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            algo.save_to_path(str(args.out.resolve()))
    finally:
        algo.stop()
        ray.shutdown()
    summary = {"done": True, "iterations": args.iterations, "episode_return_mean": metric}
    print(json.dumps(summary), flush=True)
    return 0 if math.isfinite(metric) else 1


if __name__ == "__main__":
    sys.exit(main())
