"""Critical points of ``phi`` at a given gain: seeding, damped Newton refinement, deduplication, kinds.

Seeds come from four places, so that no critical point is missed at any scale:

* the goal ``q*``;
* discrete local minima of ``|grad phi|`` on a uniform grid over the search box (the arena and every
  repulsion zone);
* the same on the graded grids laid over each pair of overlapping zones (narrow gaps), plus the
  points of the alignment curve ``Gamma`` whose gain ``k(q)`` is within a factor 2 of the gain, plus
  points on the line through each such gap (perpendicular to the centre line, denser near the gap);
* for each obstacle, the sign changes of ``k(q) - k_a`` on the ray from ``q*`` through its centre,
  where the single-obstacle saddles lie (THEORY 5).

Each seed is refined by damped Newton until ``|grad phi| < 1e-8``; converged points closer than
``1e-7`` are merged and classified by the eigenvalues of ``Hess phi``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.newton import newton_roots, polish
from rantzer_envs.audit.spectrum import _pair_grid, alignment_points, overlapping_pairs
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene

#: Distance under which two refined critical points are the same point.
MERGE_DISTANCE = 1e-7


@dataclass(frozen=True)
class CriticalPoint:
    """A critical point of ``phi`` at the audited gain.

    Attributes
    ----------
    q : (x, y)
    kind : str
        ``"minimum"``, ``"saddle"`` or ``"maximum"`` from the signs of the Hessian eigenvalues.
    eigenvalues : (float, float)
        Eigenvalues of ``Hess phi`` at ``q``, ascending.
    phi : float
    is_goal : bool
        ``q`` is ``q*`` (within ``1e-6``).
    grad_norm : float
        ``|grad phi(q)|`` after refinement.
    """

    q: tuple[float, float]
    kind: str
    eigenvalues: tuple[float, float]
    phi: float
    is_goal: bool
    grad_norm: float

    @property
    def spurious_minimum(self) -> bool:
        """A local minimum other than the goal."""
        return self.kind == "minimum" and not self.is_goal


def search_box(scene: NavScene, margin: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Lower and upper corners ``(2,)`` of a box holding the arena, the goal, the start and every zone.

    Each side is at least 2 long and grows by ``margin`` times the longest side on both ends.
    """
    pts = [np.asarray(scene.goal)[None]]
    if scene.start is not None:
        pts.append(np.asarray(scene.start)[None])
    if scene.arena is not None:
        pts.append(np.asarray(scene.arena))
    if len(scene.obstacles):
        z = scene.zone_radii()[:, None]
        pts += [scene.centers - z, scene.centers + z]
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    centre, half = 0.5 * (lo + hi), np.maximum(0.5 * (hi - lo), 1.0)  # at least 2 x 2 (a bare goal)
    half = half + margin * float(np.max(2 * half))
    return centre - half, centre + half


def _grid_minima(field: SceneField, grid: FloatArray, k: float) -> FloatArray:
    """Nodes of ``grid`` ``(ny, nx, 2)`` where ``|grad phi|^2`` is no larger than at its 8 neighbours."""
    ny, nx = grid.shape[:2]
    val = np.full((ny + 2, nx + 2), np.inf)
    free = field.free(grid)
    inner = np.full((ny, nx), np.inf)
    if free.any():
        g = field.gradient(grid[free], np.full(int(free.sum()), k))
        inner[free] = np.einsum("bi,bi->b", g, g)
    val[1:-1, 1:-1] = inner
    centre = val[1:-1, 1:-1]
    is_min = np.isfinite(centre)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                is_min &= centre <= val[1 + dy : ny + 1 + dy, 1 + dx : nx + 1 + dx]
    return grid[is_min]


def _ray_seeds(field: SceneField, k: float, samples: int = 400) -> FloatArray:
    """Sign changes of ``k(q) - k`` on the ray from ``q*`` through each obstacle, behind it, in its zone."""
    scene = field.scene
    goal = field.goal
    out = []
    for o in range(len(scene.obstacles)):
        c, big_r, z = scene.centers[o], float(scene.inflated_radii[o]), float(scene.zone_radii()[o])
        u = c - goal
        u = u / np.linalg.norm(u)
        t = big_r + (z - big_r) * np.geomspace(1e-6, 1.0, samples)
        pts = c + t[:, None] * u
        free = field.free(pts)
        diff = np.where(free, field.alignment_gain(pts) - k, np.nan)
        change = np.flatnonzero(diff[:-1] * diff[1:] < 0)
        out.append(0.5 * (pts[change] + pts[change + 1]))
    return np.concatenate(out).reshape(-1, 2) if out else np.zeros((0, 2))


def _gap_axis_seeds(scene: NavScene, i: int, j: int, samples: int = 161) -> FloatArray:
    """Points on the line through the gap of discs ``i, j``, perpendicular to their centre line.

    Narrow gaps hold a saddle on (or near) this line whose Hessian is so anisotropic that grid minima
    of ``|grad phi|`` miss it; Newton from these points finds it.
    """
    c, big_r, z = scene.centers, scene.inflated_radii, scene.zone_radii()
    axis = c[j] - c[i]
    dist = float(np.linalg.norm(axis))
    u_hat = axis / dist
    v_hat = np.array([-u_hat[1], u_hat[0]])
    mid = c[i] + u_hat * (big_r[i] + (dist - big_r[i] - big_r[j]) / 2.0)
    half = float(min(z[i], z[j]))
    t = np.sign(np.linspace(-1.0, 1.0, samples)) * np.linspace(-1.0, 1.0, samples) ** 2 * half
    return mid + t[:, None] * v_hat


def _classify(eig: FloatArray) -> str:
    if eig[0] > 0:
        return "minimum"
    if eig[1] < 0:
        return "maximum"
    return "saddle"


def find_critical_points(scene: NavScene, k_a: float, *, grid_points: int = 200) -> list[CriticalPoint]:
    """All critical points of ``phi`` at gain ``k_a`` found from the seeds above, sorted by ``phi``."""
    field = SceneField(scene)
    lo, hi = search_box(scene, margin=0.02)
    xs = np.linspace(lo[0], hi[0], grid_points)
    ys = np.linspace(lo[1], hi[1], grid_points)
    seeds = [field.goal[None], _grid_minima(field, np.stack(np.meshgrid(xs, ys), axis=-1), k_a)]
    seeds.append(_ray_seeds(field, k_a))
    z = scene.zone_radii()
    for i, j in overlapping_pairs(scene):
        grid, subset = _pair_grid(scene, i, j)
        sub = SceneField(scene, subset)
        seeds.append(_grid_minima(sub, grid, k_a))
        dist = np.linalg.norm(grid[..., None, :] - scene.centers, axis=-1)
        region = (dist[..., i] < z[i]) & (dist[..., j] < z[j])
        gamma = alignment_points(sub, grid, region)
        ratio = sub.alignment_gain(gamma) / k_a
        seeds.append(gamma[(ratio > 0.5) & (ratio < 2.0)])
        seeds.append(_gap_axis_seeds(scene, i, j))
    q0 = np.concatenate(seeds)
    res = newton_roots(field, q0, k_a)
    fine = polish(field, res.q[res.converged], k_a)
    found, gnorm = fine.q[fine.converged], fine.grad_norm[fine.converged]
    order = np.lexsort((found[:, 1], found[:, 0]))
    found, gnorm = found[order], gnorm[order]
    unique: list[int] = []
    for n in range(found.shape[0]):
        if not any(np.linalg.norm(found[n] - found[m]) < MERGE_DISTANCE for m in unique):
            unique.append(n)
    pts, gnorm = found[unique], gnorm[unique]
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    eig = np.linalg.eigvalsh(ncore.hess_phi(pts, scene.goal, k_a, *args))
    values = ncore.phi(pts, scene.goal, k_a, *args)
    out = [
        CriticalPoint(
            q=(float(p[0]), float(p[1])),
            kind=_classify(w),
            eigenvalues=(float(w[0]), float(w[1])),
            phi=float(v),
            is_goal=bool(np.linalg.norm(p - field.goal) < 1e-6),
            grad_norm=float(gn),
        )
        for p, w, v, gn in zip(pts, eig, values, gnorm)
    ]
    return sorted(out, key=lambda c: c.phi)
