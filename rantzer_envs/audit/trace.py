"""The paper's trace condition: the minimum of ``trace Hess phi`` over free space.

See docs/theory.md, "Derivatives and traces" and "The gain bounds".
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from rantzer_envs.audit.basins import start_region
from rantzer_envs.audit.field import SceneField
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene


def trace_minimum(
    scene: NavScene,
    k_a: float,
    *,
    grid_points: int = 400,
    refine: int = 6,
    field: SceneField | None = None,
) -> tuple[float, FloatArray]:
    """``min trace Hess phi`` over free space in the arena, and where it is attained ``(2,)``.

    A grid over the arena, then Nelder-Mead from the ``refine`` lowest nodes. ``trace Hess phi`` is
    ``4 k_a`` outside every zone and ``+inf`` at obstacle surfaces, so the minimum is attained on
    the quintic branch of some zone, or is ``4 k_a``. With ``field`` (an indexed field of ``scene``)
    the trace is that of its Hessian, each point seeing only the obstacles whose zones reach it.
    """
    lo, hi = start_region(scene)
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    test = SceneField(scene) if field is None else field

    def trace(q: FloatArray) -> FloatArray:
        if field is None:
            return np.asarray(ncore.trace_hess_phi(q, k_a, *args), dtype=np.float64)
        h = field.repulsive_hessian(q)
        return np.asarray(4.0 * k_a + h[..., 0, 0] + h[..., 1, 1], dtype=np.float64)

    xs = np.linspace(lo[0], hi[0], grid_points)
    ys = np.linspace(lo[1], hi[1], grid_points)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    grid = grid[test.free(grid)]
    values = trace(grid)
    order = np.argsort(values)[:refine]

    def objective(p: FloatArray) -> float:
        if np.any(p < lo) or np.any(p > hi):
            return float("inf")
        if not bool(test.free(p[None])[0]):
            return float("inf")
        return float(trace(p[None])[0])

    best_v, best_q = float(values[order[0]]), grid[order[0]]
    for n in order:
        res = minimize(objective, grid[n], method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-12})
        if np.isfinite(res.fun) and res.fun < best_v:
            best_v, best_q = float(res.fun), np.asarray(res.x)
    return best_v, best_q
