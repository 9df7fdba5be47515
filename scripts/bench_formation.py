"""Step-time benchmark of formation_v0 against MPE2's simple_spread, scaling to N = 1000, and a soak run.

    python scripts/bench_formation.py                       # speed section (ratios printed)
    python scripts/bench_formation.py --soak-steps 100000   # also the soak: N = 100, random + extreme actions
    python scripts/bench_formation.py --no-mpe              # without MPE2 (``pip install mpe2``)

The MPE2 peer is ``simple_spread_v4`` (mpe2 >= 1.2) or ``simple_spread_v3`` (mpe2 1.0 and 1.1), whichever
the installed mpe2 has (:func:`simple_spread`). ``run_formation_section(args)`` returns the printed lines
(``scripts/bench_throughput.py`` imports it).
Timings are the best of ``--repeats`` interleaved rounds (robust to other processes on the machine). The
N = 4 figures: ``square`` with random actions (the acceptance case) and ``paper-fig2-wide`` with all four
robots sensing each other at every step (the worst case of the sensing path).
"""

from __future__ import annotations

import argparse
import gc
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from rantzer_envs import formation_v0

#: Acceptance limits: formation_v0 at most this fraction of MPE2's step time, and the N = 1000 / N = 100 ratio.
MAX_RATIO_VS_MPE = 0.2
MAX_SCALING_RATIO = 15.0


#: Options of the formation section and their defaults (attribute names of the ``args`` namespace).
DEFAULTS: dict[str, Any] = {
    "formation_steps": 2000,
    "formation_large_steps": 100,
    "formation_repeats": 5,
    "formation_sizes": (100, 1000),
    "soak_steps": 0,
    "no_mpe": False,
}


def add_formation_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the formation section (prefixed, so ``bench_throughput.py`` can add them to its own)."""
    d = DEFAULTS
    parser.add_argument("--formation-steps", type=int, default=d["formation_steps"], help="timed steps per round, N=4")
    parser.add_argument(
        "--formation-large-steps", type=int, default=d["formation_large_steps"], help="timed steps per round, large N"
    )
    parser.add_argument(
        "--formation-repeats", type=int, default=d["formation_repeats"], help="interleaved rounds; the best is kept"
    )
    parser.add_argument(
        "--formation-sizes", type=int, nargs=2, default=d["formation_sizes"], help="the two N of the scaling test"
    )
    parser.add_argument("--soak-steps", type=int, default=d["soak_steps"], help="soak steps at N = 100 (0: skip)")
    parser.add_argument("--no-mpe", action="store_true", help="skip the MPE2 comparison")


#: MPE2's simple_spread modules, newest first (mpe2 1.2 renamed v3 to v4).
SIMPLE_SPREAD_VERSIONS = ("simple_spread_v4", "simple_spread_v3")


def simple_spread() -> tuple[str, Any]:
    """``(name, module)`` of the newest ``mpe2.simple_spread_v*`` that imports; ``ImportError`` naming both."""
    import importlib

    for name in SIMPLE_SPREAD_VERSIONS:
        try:
            return name, importlib.import_module(f"mpe2.{name}")
        except ImportError:
            continue
    raise ImportError(
        f"mpe2 has none of {', '.join(SIMPLE_SPREAD_VERSIONS)} (pip install --no-deps mpe2, or run with --no-mpe)"
    )


def _stepper(env: Any, seed: int, scale: float) -> Callable[[int], None]:
    """A function running ``k`` steps of ``env`` with pre-drawn actions (samples of the action spaces times
    ``scale``), resetting when the episode ends."""
    env.reset(seed=seed)
    for k, a in enumerate(env.possible_agents):
        env.action_space(a).seed(seed + k)
    pool = [{a: scale * env.action_space(a).sample() for a in env.possible_agents} for _ in range(16)]

    def run(k: int) -> None:
        for t in range(k):
            if not env.agents:
                env.reset()
            env.step(pool[t % 16])

    run(10)
    return run


def _crowded_stepper(env: Any) -> Callable[[int], None]:
    """Worst case at N = 4: every robot senses the other three at every step (zero actions)."""
    env.reset(seed=0, options={"start": 0.6 * env.config.spec.desired})
    zero = {a: np.zeros(2, dtype=np.float32) for a in env.possible_agents}
    obs, *_ = env.step(zero)
    if not all(env.layout.decode(o).sensed_valid.all() for o in obs.values()):
        raise RuntimeError("crowded benchmark: robots must sense each other")

    def run(k: int) -> None:
        for _ in range(k):
            env.step(zero)

    return run


def _best_step_time(runners: dict[str, tuple[Callable[[int], None], int]], repeats: int) -> dict[str, float]:
    """Seconds per step of each runner: best of ``repeats`` interleaved rounds."""
    best = dict.fromkeys(runners, float("inf"))
    for _ in range(repeats):
        for name, (run, steps) in runners.items():
            gc.collect()
            start = time.perf_counter()
            run(steps)
            best[name] = min(best[name], (time.perf_counter() - start) / steps)
    return best


def run_formation_section(args: argparse.Namespace) -> list[str]:
    """Run the speed (and, with ``opt["soak_steps"]``, the soak) benchmarks; return the printed lines.

    Options missing from ``args`` take their :data:`DEFAULTS`.
    """
    opt = {name: getattr(args, name, default) for name, default in DEFAULTS.items()}
    lines: list[str] = ["## formation_v0"]
    small, large = opt["formation_sizes"]
    crowded = formation_v0.parallel_env(formation="paper-fig2-wide", max_cycles=10**9)
    runners: dict[str, tuple[Callable[[int], None], int]] = {
        "formation_v0 square N=4": (
            _stepper(formation_v0.parallel_env(formation="square"), 0, 0.3),
            opt["formation_steps"],
        ),
        "formation_v0 N=4 all sensing": (_crowded_stepper(crowded), opt["formation_steps"]),
        f"formation_v0 grid N={small}": (
            _stepper(formation_v0.parallel_env(formation="grid", num_robots=small), 0, 0.3),
            opt["formation_large_steps"],
        ),
        f"formation_v0 grid N={large}": (
            _stepper(formation_v0.parallel_env(formation="grid", num_robots=large), 0, 0.3),
            opt["formation_large_steps"],
        ),
    }
    if not opt["no_mpe"]:
        version, module = simple_spread()
        mpe = module.parallel_env(N=3, continuous_actions=True, max_cycles=25)
        peer = f"mpe2 {version} N=3"
        runners[peer] = (_stepper(mpe, 0, 1.0), opt["formation_steps"])
    times = _best_step_time(runners, opt["formation_repeats"])
    for name, t in times.items():
        lines.append(f"{name:32s} {t * 1e6:10.1f} us/step")
    if not opt["no_mpe"]:
        for name in ("formation_v0 square N=4", "formation_v0 N=4 all sensing"):
            ratio = times[name] / times[peer]
            verdict = "ok" if ratio <= MAX_RATIO_VS_MPE else "TOO SLOW"
            lines.append(f"ratio {name} / mpe2 simple_spread N=3: {ratio:.3f} (limit {MAX_RATIO_VS_MPE}) {verdict}")
    scaling = times[f"formation_v0 grid N={large}"] / times[f"formation_v0 grid N={small}"]
    verdict = "ok" if scaling <= MAX_SCALING_RATIO else "TOO SLOW"
    lines.append(f"ratio grid N={large} / N={small}: {scaling:.2f} (limit {MAX_SCALING_RATIO}) {verdict}")
    if opt["soak_steps"] > 0:
        lines.extend(soak(opt["soak_steps"]))
    return lines


def _rss_bytes() -> int:
    """Resident set size of this process (Linux ``/proc``; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource

        return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def soak(steps: int, num_robots: int = 100, seed: int = 0) -> list[str]:
    """``steps`` steps of the ``random`` preset at ``num_robots`` with random and extreme actions.

    Every other step uses extreme actions (components of +-1e6, +-1 and 0, clipped and saturated by the
    env). Checks that every observation, reward and state is finite; memory is the resident set size after
    the first tenth of the run and at its end.

    Raises
    ------
    RuntimeError
        On a non-finite value.
    """
    env = formation_v0.parallel_env(formation="random", num_robots=num_robots, max_cycles=500)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    extremes = np.array([-1e6, -1.0, 0.0, 1.0, 1e6], dtype=np.float32)
    agents = env.possible_agents
    start = time.perf_counter()
    rss: list[int] = []
    episodes = collisions = 0
    for t in range(steps):
        if not env.agents:
            env.reset()
            episodes += 1
        if t % 2:
            acts = rng.choice(extremes, size=(num_robots, 2))
        else:
            acts = rng.uniform(-1, 1, size=(num_robots, 2)).astype(np.float32)
        obs, rew, _term, _trunc, infos = env.step(dict(zip(agents, acts)))
        if not (np.isfinite(np.stack(list(obs.values()))).all() and np.isfinite(list(rew.values())).all()):
            raise RuntimeError(f"soak: non-finite observation or reward at step {t}")
        if not np.isfinite(env.state()).all():
            raise RuntimeError(f"soak: non-finite state at step {t}")
        collisions += bool(infos[agents[0]]["collision"])
        if t in (steps // 10, steps - 1):
            gc.collect()
            rss.append(_rss_bytes())
    elapsed = time.perf_counter() - start
    growth = rss[-1] - rss[0]
    return [
        f"soak random N={num_robots}: {steps} steps in {elapsed:.1f} s, {episodes} resets, "
        f"{collisions} collisions, all finite",
        f"soak memory (RSS): {rss[0] / 1e6:.1f} MB after 10%, {rss[-1] / 1e6:.1f} MB at end "
        f"(growth {growth / 1e6:.2f} MB)",
    ]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_formation_arguments(parser)
    args = parser.parse_args(argv)
    for line in run_formation_section(args):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
