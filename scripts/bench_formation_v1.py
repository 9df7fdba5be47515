"""Agent-steps per second of the batched formation_v1, side by side with its peers in one process.

    python scripts/bench_formation_v1.py                                  # without the VMAS peer
    python scripts/bench_formation_v1.py --peer-path /path/to/vmas/site   # with VMAS navigation

Every figure is a ratio of two rates measured in this run: each rate is the best of ``--repeats`` interleaved
rounds (other processes on the machine slow both sides alike), random actions, copies reset as they end.

| figure                                               | peer                                       | target |
|------------------------------------------------------|--------------------------------------------|--------|
| batched, N = 4, B = 1024, 8 obstacles, agent-steps/s | ``parallel_env`` copies in a loop, N = 4   | >= 30x |
| the same                                             | VMAS ``navigation``, 4 agents, same B      | >= 20x |
| batched, N = 16, B = 256, 8 obstacles, agent-steps/s | ``parallel_env`` copies in a loop, N = 16  | >= 20x |
| one copy, N = 1000 robots, 1000 obstacles: step time | the same at N = 100                        | <= 12x |

The loop is the faster of formation_v0's and formation_v1's (both are printed; v0 has no obstacles).
A loop's rate does not depend on how many copies it steps (one Python ``step`` after another), so the loops
step ``--loop-copies`` copies. VMAS (``pip install vmas``, not a dependency: give the directory it is installed
in with ``--peer-path``) steps ``navigation`` (no obstacles, its lidar and agent collisions on) with torch on
one thread, never reset (no horizon). The batched envs step on the compiled kernels when numba is installed
(the ``fast`` extra; the printed ``kernels``), on numpy otherwise.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs import formation_v0, formation_v1

#: name -> (target, "min" if the ratio must be at or above it, "max" if at or below).
TARGETS: dict[str, tuple[float, str]] = {
    "batched N=4 / loop N=4": (30.0, "min"),
    "batched N=4 / VMAS navigation N=4": (20.0, "min"),
    "batched N=16 / loop N=16": (20.0, "min"),
    "t(N=large) / t(N=small)": (12.0, "max"),
}
#: Obstacles per unit area of the scaling figure's field: the default field's (8 obstacles in 12 x 12).
SCALING_DENSITY = 8 / 144.0

#: A runner: ``run(k)`` steps ``k`` times; ``agents`` agent-steps per step.
Runner = tuple[Callable[[int], None], int]


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--batch", type=int, default=1024, help="B of the N = 4 figures")
    p.add_argument("--batch-16", type=int, default=256, help="B of the N = 16 figure")
    p.add_argument("--obstacles", type=int, default=8, help="obstacles per copy of the batched figures")
    p.add_argument("--steps", type=int, default=50, help="timed batched steps per round")
    p.add_argument("--loop-copies", type=int, default=8, help="parallel_env copies stepped by the loops")
    p.add_argument("--loop-steps", type=int, default=100, help="timed loop steps per round (each steps every copy)")
    p.add_argument("--sizes", type=int, nargs=2, default=(100, 1000), help="the two N of the scaling figure")
    p.add_argument("--large-obstacles", type=int, default=1000, help="obstacles of the scaling figure")
    p.add_argument("--large-steps", type=int, default=20, help="timed steps per round, scaling figure")
    p.add_argument("--repeats", type=int, default=5, help="interleaved rounds; the best is kept")
    p.add_argument("--kernels", default="auto", choices=("auto", "numpy", "numba"), help="batched step kernels")
    p.add_argument("--peer-path", default=None, help="a directory holding the vmas package (adds the VMAS figure)")
    p.add_argument("--seed", type=int, default=0)
    return p


def action_pool(rng: np.random.Generator, shape: tuple[int, ...], scale: float = 1.0) -> list[np.ndarray]:
    """16 arrays of uniform actions in ``[-scale, scale]`` (float32), drawn once and cycled."""
    return [(scale * rng.uniform(-1.0, 1.0, size=shape)).astype(np.float32) for _ in range(16)]


def loop_runner(make_env: Callable[[], Any], copies: int, seed: int) -> Runner:
    """``copies`` PettingZoo parallel envs stepped one after another (each reset when its episode ends)."""
    envs = [make_env() for _ in range(copies)]
    for k, env in enumerate(envs):
        env.reset(seed=seed + k)
    agents = list(envs[0].possible_agents)
    rng = np.random.default_rng(seed)
    pool = [{a: row for a, row in zip(agents, acts)} for acts in action_pool(rng, (len(agents), 2))]

    def run(k: int) -> None:
        for t in range(k):
            actions = pool[t % 16]
            for env in envs:
                if not env.agents:
                    env.reset()
                env.step(actions)

    run(2)
    return run, copies * len(agents)


def batched_runner(env: Any, seed: int) -> Runner:
    """The batched engine (auto-reset on), stepped with pre-drawn actions ``(B, N, 2)``."""
    env.reset(seed=seed)
    pool = action_pool(np.random.default_rng(seed), (env.num_envs, env.num_agents, 2))

    def run(k: int) -> None:
        for t in range(k):
            env.step(pool[t % 16])

    run(3)
    return run, env.num_envs * env.num_agents


def vmas_runner(peer_path: str, n_agents: int, num_envs: int, seed: int) -> Runner:
    """VMAS ``navigation`` with ``n_agents`` agents, ``num_envs`` copies, torch on one thread, never reset."""
    if not (Path(peer_path) / "vmas" / "__init__.py").is_file():
        raise ImportError(f"no vmas package in {peer_path}")
    if peer_path not in sys.path:
        sys.path.insert(0, peer_path)
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env(
        "navigation", num_envs=num_envs, device="cpu", continuous_actions=True, seed=seed, n_agents=n_agents
    )
    env.reset()
    gen = torch.Generator().manual_seed(seed)
    pool = [[2.0 * torch.rand(num_envs, 2, generator=gen) - 1.0 for _ in range(n_agents)] for _ in range(16)]

    def run(k: int) -> None:
        with torch.no_grad():
            for t in range(k):
                env.step(pool[t % 16])

    run(3)
    return run, num_envs * n_agents


def best_rates(runners: dict[str, tuple[Runner, int]], repeats: int) -> dict[str, float]:
    """Agent-steps per second of each runner (``(runner, steps per round)``): best of ``repeats`` rounds."""
    best = dict.fromkeys(runners, 0.0)
    for _ in range(repeats):
        for name, ((run, agents), steps) in runners.items():
            gc.collect()
            start = time.perf_counter()
            run(steps)
            best[name] = max(best[name], agents * steps / (time.perf_counter() - start))
    return best


def verdict(name: str, value: float) -> str:
    """``"ok"`` or ``"MISSED"`` for a figure of :data:`TARGETS`."""
    target, kind = TARGETS[name]
    good = value >= target if kind == "min" else value <= target
    return f"(target {'>=' if kind == 'min' else '<='} {target:g}) {'ok' if good else 'MISSED'}"


def scaling_field(num_obstacles: int) -> dict[str, Any]:
    """The random obstacle field of the scaling figure: ``num_obstacles`` discs at :data:`SCALING_DENSITY`."""
    return {"num_obstacles": num_obstacles, "half_size": 0.5 * math.sqrt(num_obstacles / SCALING_DENSITY)}


def ratio_line(name: str, value: float) -> str:
    """One printed ratio with its target and verdict."""
    return f"ratio {name}: {value:.2f} {verdict(name, value)}"


def main(argv: list[str] | None = None) -> int:
    """Measure and print every figure (the verdicts are printed, not enforced); 0, or 2 when ``--peer-path``
    holds no importable vmas."""
    args = build_parser().parse_args(argv)
    seed, kernels = args.seed, args.kernels
    world = {"obstacles": args.obstacles}
    n4 = {"formation": "square", **world}
    n16 = {"formation": "grid", "num_robots": 16, **world}
    v0_16 = {"formation": "grid", "num_robots": 16}
    b4 = formation_v1.batched_env(num_envs=args.batch, kernels=kernels, **n4)
    b16 = formation_v1.batched_env(num_envs=args.batch_16, kernels=kernels, **n16)
    copies, loop_steps = args.loop_copies, args.loop_steps
    runners: dict[str, tuple[Runner, int]] = {
        "v0 loop N=4": (loop_runner(lambda: formation_v0.parallel_env(formation="square"), copies, seed), loop_steps),
        "v1 loop N=4": (loop_runner(lambda: formation_v1.parallel_env(**n4), copies, seed), loop_steps),
        "v0 loop N=16": (loop_runner(lambda: formation_v0.parallel_env(**v0_16), copies, seed), loop_steps),
        "v1 loop N=16": (loop_runner(lambda: formation_v1.parallel_env(**n16), copies, seed), loop_steps),
        "batched N=4": (batched_runner(b4, seed), args.steps),
        "batched N=16": (batched_runner(b16, seed), args.steps),
    }
    if args.peer_path is not None:
        try:
            runners["VMAS navigation N=4"] = (vmas_runner(args.peer_path, 4, args.batch, seed), args.steps)
        except ImportError as exc:
            print(f"--peer-path={args.peer_path}: cannot import vmas from it ({exc})", file=sys.stderr)
            return 2
    small, large = args.sizes
    field = scaling_field(args.large_obstacles)
    for size in (small, large):
        env = formation_v1.batched_env(num_envs=1, kernels=kernels, formation="grid", num_robots=size, obstacles=field)
        runners[f"one copy N={size}"] = (batched_runner(env, seed), args.large_steps)
    rates = best_rates(runners, args.repeats)
    load = os.getloadavg()[0]
    print(f"## formation_v1 speed (kernels {b4.kernels}; load average {load:.2f} on {os.cpu_count()} CPUs)")
    shapes = {"batched N=4": f"B={args.batch}, {args.obstacles} obstacles", "batched N=16": f"B={args.batch_16}"}
    shapes["VMAS navigation N=4"] = f"B={args.batch}, torch threads 1"
    for name, rate in rates.items():
        print(f"{name:24s} {rate / 1e3:12.1f} k agent-steps/s  {shapes.get(name, '')}".rstrip())
    for n in (4, 16):
        loop = max(rates[f"v0 loop N={n}"], rates[f"v1 loop N={n}"])  # the faster loop is the peer
        for version in ("v0", "v1"):
            print(
                f"batched N={n} / {version} loop N={n}: {rates[f'batched N={n}'] / rates[f'{version} loop N={n}']:.1f}"
            )
        print(ratio_line(f"batched N={n} / loop N={n}", rates[f"batched N={n}"] / loop))
    if "VMAS navigation N=4" in rates:
        print(ratio_line("batched N=4 / VMAS navigation N=4", rates["batched N=4"] / rates["VMAS navigation N=4"]))
    # step times of one copy: agents / rate
    t_small = small / rates[f"one copy N={small}"]
    t_large = large / rates[f"one copy N={large}"]
    times = f"t(N={small}) {t_small * 1e3:.3f} ms, t(N={large}) {t_large * 1e3:.3f} ms"
    print(f"one copy, {args.large_obstacles} obstacles: {times}")
    print(ratio_line("t(N=large) / t(N=small)", t_large / t_small))
    return 0


if __name__ == "__main__":
    sys.exit(main())
