"""Critical points of ``phi`` at a given gain: seeding, damped Newton refinement, deduplication, kinds.

Seeds come from four places, so that no critical point is missed at any scale:

* the goal ``q*``;
* discrete local minima of ``|grad phi|`` on a uniform grid over the search box (the arena and every
  repulsion zone);
* the same on the graded grids laid over each pair of overlapping zones (narrow gaps), plus the
  points of the alignment curve ``Gamma`` whose gain ``k(q)`` is within a factor 2 of the gain, plus
  points on the line through each such gap (perpendicular to the centre line, denser near the gap);
* for each obstacle, the sign changes of ``k(q) - k_a`` on the ray from ``q*`` through its centre,
  where the single-obstacle saddles lie (docs/theory.md, "What is true").

Each seed is refined by damped Newton until ``|grad phi| < 1e-8``; converged points closer than
``1e-7`` are merged and classified by the eigenvalues of ``Hess phi``. Seeds are refined in batches of
``NEWTON_BATCH`` (each seed's iteration is independent of the others), with the scene's local field.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.audit.lens import grid_minima_many
from rantzer_envs.audit.newton import newton_roots, polish
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene

#: Distance under which two refined critical points are the same point.
MERGE_DISTANCE = 1e-7
#: Gaps (relative to the smaller zone radius) that get seeds on their axis: in wider ones the graded grid
#: resolves the gap's saddle (at least 8 nodes across it), so the axis adds only work.
NARROW_GAP = 0.3
#: Seeds refined together (bounds the memory of the Newton iterations).
NEWTON_BATCH = 40_000
#: Obstacles whose rays are sampled together.
RAY_BATCH = 500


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
    return grid_minima_many(field, [grid], k)[0]


def _ray_seeds(field: SceneField, k: float, samples: int = 400) -> FloatArray:
    """Sign changes of ``k(q) - k`` on the ray from ``q*`` through each obstacle, behind it, in its zone."""
    scene = field.scene
    goal = field.goal
    m = len(scene.obstacles)
    out = []
    frac = np.geomspace(1e-6, 1.0, samples)
    for lo in range(0, m, RAY_BATCH):
        o = np.arange(lo, min(m, lo + RAY_BATCH))
        c, big_r, z = scene.centers[o], scene.inflated_radii[o], scene.zone_radii()[o]
        u = c - goal
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        t = big_r[:, None] + (z - big_r)[:, None] * frac
        pts = c[:, None, :] + t[..., None] * u[:, None, :]
        flat = pts.reshape(-1, 2)
        free = field.free(flat)
        diff = np.full(flat.shape[0], np.nan)
        diff[free] = field.alignment_gain(flat[free]) - k
        diff = diff.reshape(o.size, samples)
        row, col = np.nonzero(diff[:, :-1] * diff[:, 1:] < 0)
        out.append(0.5 * (pts[row, col] + pts[row, col + 1]))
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


def _narrow(scene: NavScene, i: int, j: int) -> bool:
    """A gap narrower than ``NARROW_GAP`` of the smaller zone radius (where the graded grid is refined)."""
    c, big_r, z = scene.centers, scene.inflated_radii, scene.zone_radii()
    gap = float(np.linalg.norm(c[j] - c[i])) - float(big_r[i] + big_r[j])
    return gap < NARROW_GAP * float(min(z[i], z[j]))


def _classify(eig: FloatArray) -> str:
    if eig[0] > 0:
        return "minimum"
    if eig[1] < 0:
        return "maximum"
    return "saddle"


def _pair_seeds(geo: AuditGeometry, k_a: float) -> list[FloatArray]:
    """Seeds from the graded grid over each lens: grid minima of ``|grad phi|``, points of ``Gamma`` whose
    gain is within a factor 2 of ``k_a``, and the line through the gap."""
    scene = geo.scene
    seeds = []
    sample, _owner = geo.gamma()
    ratio = sample.gains / k_a
    near = (ratio > 0.5) & (ratio < 2.0)
    seeds += geo.pair_minima(k_a)
    for i, j in geo.pairs:
        if _narrow(scene, i, j):
            seeds.append(_gap_axis_seeds(scene, i, j))
    seeds.append(sample.points[near])
    return seeds


def _refine(field: SceneField, q0: FloatArray, k_a: float) -> tuple[FloatArray, FloatArray]:
    """Newton then polishing from every seed, in batches; the converged points and their ``|grad phi|``."""
    found, gnorm = [], []
    for lo in range(0, q0.shape[0], NEWTON_BATCH):
        res = newton_roots(field, q0[lo : lo + NEWTON_BATCH], k_a)
        fine = polish(field, res.q[res.converged], k_a)
        found.append(fine.q[fine.converged])
        gnorm.append(fine.grad_norm[fine.converged])
    return np.concatenate(found).reshape(-1, 2), np.concatenate(gnorm)


def _merge(found: FloatArray) -> list[int]:
    """Indices of ``found`` (sorted) kept by the greedy merge: a point is dropped when it lies within
    ``MERGE_DISTANCE`` of an earlier kept point.

    The earliest point not yet dropped is always kept; it then drops every point within the distance
    (a ball query), so the work is one query per kept point.
    """
    if found.shape[0] == 0:
        return []
    tree = cKDTree(found)
    dropped = np.zeros(found.shape[0], dtype=bool)
    unique = []
    for n in range(found.shape[0]):
        if dropped[n]:
            continue
        unique.append(n)
        near = np.asarray(tree.query_ball_point(found[n], 2 * MERGE_DISTANCE), dtype=np.intp)
        near = near[near > n]
        dropped[near[np.linalg.norm(found[near] - found[n], axis=1) < MERGE_DISTANCE]] = True
    return unique


def find_critical_points(
    scene: NavScene, k_a: float, *, grid_points: int = 200, geometry: AuditGeometry | None = None
) -> list[CriticalPoint]:
    """All critical points of ``phi`` at gain ``k_a`` found from the seeds above, sorted by ``phi``."""
    geo = AuditGeometry.of(scene) if geometry is None else geometry
    field = geo.field
    lo, hi = search_box(scene, margin=0.02)
    xs = np.linspace(lo[0], hi[0], grid_points)
    ys = np.linspace(lo[1], hi[1], grid_points)
    seeds = [field.goal[None], _grid_minima(field, np.stack(np.meshgrid(xs, ys), axis=-1), k_a)]
    seeds.append(_ray_seeds(field, k_a))
    seeds += _pair_seeds(geo, k_a)
    found, gnorm = _refine(field, np.concatenate(seeds), k_a)
    order = np.lexsort((found[:, 1], found[:, 0]))
    found, gnorm = found[order], gnorm[order]
    unique = _merge(found)
    pts, gnorm = found[unique], gnorm[unique]
    eig = np.linalg.eigvalsh(field.hessian(pts, np.full(pts.shape[0], k_a)))
    values = field.value(pts, np.full(pts.shape[0], k_a))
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
