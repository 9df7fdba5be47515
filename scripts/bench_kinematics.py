"""The cost of a unicycle step against a holonomic step, side by side in one process (ratios).

Each figure is the best of ``--repeats`` interleaved rounds of ``--steps`` steps, ``B`` rows with ``M``
candidate discs and the arena walls: the holonomic step is the batched env's exact straight sweep
(:func:`rantzer_envs.world.contact.sweep_geometry` on slot-major discs, then ``q + alpha delta``), the
unicycle step is :func:`rantzer_envs.envs.nav.heading.unicycle_advance_geometry` (the exact arc sweep, the arc up to
the contact). ``--env``: the single ``RantzerNav-v1`` env's step with random actions (episodes reset as
they end), ``kinematics="unicycle"`` against the default holonomic robot, on the same seeded episodes;
``--batched [B ...]``: the batched env's whole step (sweep, auto-resets, sensing, reward) at ``B = 1024`` (or the
sizes given) on the numpy kernels and, with numba, the compiled ones, the same seeded random scenes and actions
for both robots. The target is ``<= 1.2x`` (docs/theory.md, "Robots that cannot move sideways").
``--clock cpu`` times the steps by the thread's CPU time instead of the wall clock (on a busy machine the
other processes' share of the cores then does not count; the steps are single-threaded).

    python scripts/bench_kinematics.py [--rows 1 1024] [--discs 8] [--steps 200] [--repeats 15] [--env] [--batched]
                                       [--clock {wall,cpu}]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from rantzer_envs.envs.nav.heading import unicycle_advance_geometry
from rantzer_envs.world.contact import Discs, geometry, sweep_geometry

#: The clocks of ``--clock``: the wall clock, or the calling thread's CPU time.
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.thread_time}


def _best(fn: Callable[[], object], steps: int, clock: Callable[[], float] = time.perf_counter) -> float:
    t0 = clock()
    for _ in range(steps):
        fn()
    return (clock() - t0) / steps


def measure(
    rows: int, discs: int, steps: int, repeats: int, seed: int = 0, clock: Callable[[], float] = time.perf_counter
) -> dict[str, float]:
    """Seconds per step of both kinematics (best of ``repeats``) and their ratio."""
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-4.0, 4.0, (rows, discs, 2))
    rho = rng.uniform(0.2, 0.5, (rows, discs))
    q = rng.uniform(-0.2, 0.2, (rows, 2))
    theta = rng.uniform(-np.pi, np.pi, rows)
    v = rng.uniform(-1.0, 1.0, rows)
    omega = rng.uniform(-1.0, 1.0, rows)
    dt = 0.1
    lo, hi = np.full((rows, 2), -5.0), np.full((rows, 2), 5.0)
    slot = Discs(centers[..., 0].T.copy(), centers[..., 1].T.copy(), rho.T.copy(), (rho**2).T.copy())
    delta = (v * dt)[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    state = np.column_stack([q, theta])

    geo = geometry(q, slot)  # both steps read the geometry the sensing of the last position computed

    def holonomic() -> object:
        alpha = sweep_geometry(q, delta, geo, slot, lo, hi, 1e-9)
        return q + np.minimum(alpha, 1.0)[:, None] * delta

    def unicycle() -> object:
        return unicycle_advance_geometry(state, v, omega, dt, geo, slot, lo, hi, 1e-9)

    best = {"holonomic": np.inf, "unicycle": np.inf}
    for _ in range(repeats):
        best["holonomic"] = min(best["holonomic"], _best(holonomic, steps, clock))
        best["unicycle"] = min(best["unicycle"], _best(unicycle, steps, clock))
    best["ratio"] = best["unicycle"] / best["holonomic"]
    return best


def measure_env(
    steps: int, repeats: int, seed: int = 0, clock: Callable[[], float] = time.perf_counter
) -> dict[str, float]:
    """Seconds per step of the single env, holonomic and unicycle (best of ``repeats``), and their ratio."""
    from rantzer_envs.envs.nav.single import RantzerNavEnv

    envs = {kind: RantzerNavEnv(kinematics=kind) for kind in ("holonomic", "unicycle")}
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 2)).astype(np.float32)
    best = {kind: np.inf for kind in envs}
    for r in range(repeats):
        for kind, env in envs.items():
            env.reset(seed=seed + r)
            t0 = clock()
            for a in actions:
                _, _, terminated, truncated, _ = env.step(a)
                if terminated or truncated:
                    env.reset()
            best[kind] = min(best[kind], (clock() - t0) / steps)
    return {"holonomic": best["holonomic"], "unicycle": best["unicycle"], "ratio": best["unicycle"] / best["holonomic"]}


def measure_batched(
    rows: int, kernels: str, steps: int, repeats: int, seed: int = 0, clock: Callable[[], float] = time.perf_counter
) -> dict[str, float]:
    """Seconds per step of the batched env (``kernels``), holonomic and unicycle, on the same seeded random
    scenes and actions (best of ``repeats`` interleaved rounds), and their ratio."""
    from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv

    envs = {kind: RantzerNavVectorEnv(rows, kinematics=kind, kernels=kernels) for kind in ("holonomic", "unicycle")}
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, rows, 2)).astype(np.float32)
    best = {kind: np.inf for kind in envs}
    for env in envs.values():  # warm up (the compiled kernels' first call)
        env.reset(seed=seed)
        env.step(actions[0])
    for r in range(repeats):
        for kind, env in envs.items():
            env.reset(seed=seed + r)
            t0 = clock()
            for a in actions:
                env.step(a)
            best[kind] = min(best[kind], (clock() - t0) / steps)
    return {"holonomic": best["holonomic"], "unicycle": best["unicycle"], "ratio": best["unicycle"] / best["holonomic"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[1, 1024], help="batch sizes B")
    parser.add_argument("--discs", type=int, default=8, help="candidate discs per row")
    parser.add_argument("--steps", type=int, default=200, help="steps per round")
    parser.add_argument(
        "--repeats",
        type=int,
        default=15,
        help="interleaved rounds, the best kept (with 5 the batched ratio swung from 1.09 to 1.30 between runs)",
    )
    parser.add_argument("--env", action="store_true", help="also the single env's step (target <= 1.2x)")
    parser.add_argument(
        "--batched",
        type=int,
        nargs="*",
        default=None,
        metavar="B",
        help="also the batched env's whole step at these batch sizes (default 1024), numpy and numba kernels "
        "(target <= 1.2x)",
    )
    parser.add_argument(
        "--clock", choices=sorted(CLOCKS), default="wall", help="wall clock (default) or the thread's CPU time"
    )
    args = parser.parse_args(argv)
    clock = CLOCKS[args.clock]
    for rows in args.rows:
        r = measure(rows, args.discs, args.steps, args.repeats, clock=clock)
        print(
            f"B={rows:5d} M={args.discs}: holonomic {r['holonomic'] * 1e6:9.1f} us/step, "
            f"unicycle {r['unicycle'] * 1e6:9.1f} us/step, ratio {r['ratio']:.2f}x"
        )
    if args.env:
        r = measure_env(10 * args.steps, args.repeats, clock=clock)
        print(
            f"single env: holonomic {r['holonomic'] * 1e6:9.1f} us/step, "
            f"unicycle {r['unicycle'] * 1e6:9.1f} us/step, ratio {r['ratio']:.2f}x (target <= 1.2x)"
        )
    if args.batched is not None:
        from rantzer_envs.envs.nav.compiled import compiled_kernels

        kernels = ["numpy"] + (["numba"] if compiled_kernels() is not None else [])
        for rows in args.batched or [1024]:
            for kind in kernels:
                r = measure_batched(rows, kind, args.steps, args.repeats, clock=clock)
                print(
                    f"batched env ({kind}) B={rows}: holonomic {r['holonomic'] * 1e6:9.1f} us/step, "
                    f"unicycle {r['unicycle'] * 1e6:9.1f} us/step, ratio {r['ratio']:.2f}x (target <= 1.2x)"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
