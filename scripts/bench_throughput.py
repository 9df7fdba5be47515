"""Throughput of RantzerNav side by side with its references, ratios printed; optional soak runs.

    python scripts/bench_throughput.py                # navigation: every speed and memory figure of v1
    python scripts/bench_throughput.py --nav-soak     # also the soak: 1e5 single, 1e6 batched env-steps
    python scripts/bench_throughput.py --section all  # navigation and formation (scripts/bench_formation.py)

The navigation section is ``scripts/bench_nav_speed.py`` (its docstring lists the figures, peers and
targets); the formation section is ``scripts/bench_formation.py``. Both are imported by path.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np

import rantzer_envs  # noqa: F401  (registers the ids)

NAV_ID = "rantzer_envs:RantzerNav-v1"
NAV_SCRIPT = Path(__file__).with_name("bench_nav_speed.py")
FORMATION_SCRIPT = Path(__file__).with_name("bench_formation.py")


def load_script(path: Path) -> ModuleType:
    """A sibling benchmark script, imported by path."""
    if not path.exists():
        raise SystemExit(f"{path.name} not found next to {Path(__file__).name}")
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


NAV = load_script(NAV_SCRIPT)
rss_bytes = NAV.rss_bytes


def add_soak_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--nav-soak", action="store_true", help="run the soak after the speed section")
    parser.add_argument("--nav-soak-single", type=int, default=100_000, help="single-env soak steps")
    parser.add_argument("--nav-soak-batched", type=int, default=1_000_000, help="batched soak env-steps")


def _soak_actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random actions mixed with extreme ones: huge, tiny, zero, box corners, far outside the box."""
    a = rng.uniform(-1, 1, shape)
    kind = rng.integers(0, 6, shape[:-1])
    a[kind == 1] *= 1e6
    a[kind == 2] *= 1e-12
    a[kind == 3] = 0.0
    a[kind == 4] = np.sign(a[kind == 4])
    a[kind == 5] *= 37.0
    return a.astype(np.float32)


def soak_single(steps: int, seed: int = 0) -> tuple[list[str], bool]:
    """``steps`` single-env steps with random and extreme actions; checks finiteness and resident memory."""
    env = gym.make(NAV_ID)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    rss = []
    episodes = collisions = 0
    finite = True
    t0 = time.perf_counter()
    block = 10_000
    for start in range(0, steps, block):
        actions = _soak_actions(rng, (min(block, steps - start), 2))
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            if not (np.all(np.isfinite(obs)) and np.isfinite(float(reward)) and np.isfinite(info["clearance"])):
                finite = False
            collisions += info["collision"]
            if terminated or truncated:
                episodes += 1
                env.reset()
        rss.append(rss_bytes())
    elapsed = time.perf_counter() - t0
    return _soak_lines("single", steps, elapsed, episodes, collisions, finite, rss), finite


def soak_batched(env_steps: int, num_envs: int = 1024, seed: int = 0) -> tuple[list[str], bool]:
    """About ``env_steps`` batched env-steps (``num_envs`` at a time) with random and extreme actions."""
    env = gym.make_vec(NAV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    steps = max(1, -(-env_steps // num_envs))
    rss = []
    episodes = collisions = 0
    finite = True
    t0 = time.perf_counter()
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(_soak_actions(rng, (num_envs, 2)))
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))):
            finite = False
        episodes += int(np.sum(terminated | truncated))
        collisions += int(np.sum(info["collision"]))
        if (k + 1) % max(1, steps // 10) == 0:
            rss.append(rss_bytes())
    elapsed = time.perf_counter() - t0
    return _soak_lines(f"batched B={num_envs}", steps * num_envs, elapsed, episodes, collisions, finite, rss), finite


def _soak_lines(
    label: str, steps: int, elapsed: float, episodes: int, collisions: int, finite: bool, rss: list[int]
) -> list[str]:
    first = rss[min(1, len(rss) - 1)]
    growth = rss[-1] - first
    return [
        f"soak {label}: {steps:,} env-steps in {elapsed:.1f} s, {episodes:,} episodes ended, {collisions:,} "
        f"collisions, {'all finite' if finite else 'NON-FINITE VALUES SEEN'}",
        f"soak {label} memory (RSS): {first / 1e6:.1f} MB after 10-20%, {rss[-1] / 1e6:.1f} MB at end "
        f"(growth {growth / 1e6:+.2f} MB)",
    ]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--section", choices=("nav", "formation", "all"), default="nav")
    NAV.add_nav_arguments(parser)
    add_soak_arguments(parser)
    formation = load_script(FORMATION_SCRIPT) if FORMATION_SCRIPT.exists() else None
    if formation is not None:
        formation.add_formation_arguments(parser)
    args = parser.parse_args(argv)
    ok = True
    if args.section in ("nav", "all"):
        for line in NAV.run_nav_section(args):
            print(line, flush=True)
        if args.nav_soak:
            for lines, finite in (soak_single(args.nav_soak_single), soak_batched(args.nav_soak_batched)):
                for line in lines:
                    print(line, flush=True)
                ok = ok and finite
    if args.section in ("formation", "all"):
        if formation is None:
            raise SystemExit(f"--section {args.section}: {FORMATION_SCRIPT} not found")
        for line in formation.run_formation_section(args):
            print(line, flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
