"""Env-steps per second of the ways to vectorise RantzerNav (default RantzerNav-v1) for SB3 (random actions, seeded).

    python baselines/bench_vec_env.py --n-envs 16 --steps 2000

Rows: SB3 ``DummyVecEnv`` and ``SubprocVecEnv`` of single envs, ``GymVectorVecEnv`` over Gymnasium's
``SyncVectorEnv`` of single envs, the raw native batched env (``gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")``, no SB3 conversion), and ``GymVectorVecEnv`` over the native env
when it supports the conversion (see :func:`rantzer_envs.sb3.make.sb3_compatible`). One "env step" is one
sub-env transition, so a VecEnv step of ``n`` envs counts ``n``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from typing import Any

ENV_ID = "RantzerNav-v1"


def _rate(step: Callable[[Any], Any], reset: Callable[[], Any], actions: Any, steps: int, n: int) -> float:
    reset()
    t0 = time.perf_counter()
    for k in range(steps):
        step(actions[k % len(actions)])
    return steps * n / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    """Print one JSON object of env-steps/s per vectorisation."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default=ENV_ID, choices=("RantzerNav-v1", "RantzerNav-v0"), help=f"default {ENV_ID}")
    p.add_argument("--n-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=2000, help="VecEnv steps per measurement")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    import gymnasium as gym
    import numpy as np
    from gymnasium.vector import SyncVectorEnv
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    import rantzer_envs  # noqa: F401  (registers the env)
    from rantzer_envs.sb3 import GymVectorVecEnv
    from rantzer_envs.sb3.make import sb3_compatible, single_env_fn

    n = args.n_envs
    rng = np.random.default_rng(args.seed)
    actions = rng.uniform(-1.0, 1.0, size=(64, n, 2)).astype(np.float32)
    fns = [single_env_fn(args.env, {}) for _ in range(n)]
    results: dict[str, float | str] = {}
    for name, make in (
        ("sb3_dummy", lambda: DummyVecEnv(fns)),  # type: ignore[arg-type]
        ("sb3_subproc", lambda: SubprocVecEnv(fns)),  # type: ignore[arg-type]
        ("adapter_over_sync", lambda: GymVectorVecEnv(SyncVectorEnv(fns))),
    ):
        venv = make()
        venv.seed(args.seed)
        results[name] = round(_rate(venv.step, venv.reset, actions, args.steps, n))
        venv.close()
    native = gym.make_vec(args.env, num_envs=n, vectorization_mode="vector_entry_point")
    reset_native = lambda: native.reset(seed=args.seed)  # noqa: E731
    results["native_raw"] = round(_rate(native.step, reset_native, actions, args.steps, n))
    if sb3_compatible(native):
        adapted = GymVectorVecEnv(native)
        adapted.seed(args.seed)
        results["adapter_over_native"] = round(_rate(adapted.step, adapted.reset, actions, args.steps, n))
    else:
        results["adapter_over_native"] = "unsupported: native env has NEXT_STEP autoreset without reset_mask"
    native.close()
    print(json.dumps({"env": args.env, "n_envs": n, "steps": args.steps, "env_steps_per_s": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
