"""The paper's trace condition: the minimum of ``trace Hess phi`` over free space (THEORY 3, 4)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from rantzer_envs.audit.basins import start_region
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene


def trace_minimum(scene: NavScene, k_a: float, *, grid_points: int = 400, refine: int = 6) -> tuple[float, FloatArray]:
    """``min trace Hess phi`` over free space in the arena, and where it is attained ``(2,)``.

    A grid over the arena, then Nelder-Mead from the ``refine`` lowest nodes. ``trace Hess phi`` is
    ``4 k_a`` outside every zone and ``+inf`` at obstacle surfaces, so the minimum is attained on
    the quintic branch of some zone, or is ``4 k_a``.
    """
    lo, hi = start_region(scene)
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    xs = np.linspace(lo[0], hi[0], grid_points)
    ys = np.linspace(lo[1], hi[1], grid_points)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    betas = scene.betas(grid)
    free = np.all(betas > 0, axis=-1) if betas.shape[-1] else np.ones(grid.shape[0], dtype=bool)
    grid = grid[free]
    values = ncore.trace_hess_phi(grid, k_a, *args)
    order = np.argsort(values)[:refine]

    def objective(p: FloatArray) -> float:
        if np.any(p < lo) or np.any(p > hi):
            return float("inf")
        b = scene.betas(p)
        if b.size and np.any(b <= 0):
            return float("inf")
        return float(ncore.trace_hess_phi(p, k_a, *args))

    best_v, best_q = float(values[order[0]]), grid[order[0]]
    for n in order:
        res = minimize(objective, grid[n], method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-12})
        if np.isfinite(res.fun) and res.fun < best_v:
            best_v, best_q = float(res.fun), np.asarray(res.x)
    return best_v, best_q
