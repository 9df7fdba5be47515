"""The figure of a formation-world audit (``rantzer audit FORMATION --scene ... --plot FILE``): the team's flows
at the audited gain and at the safe gain, the certified spurious minima, the obstacles and their zones."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.audit.formation_goal import WorldReport, world_flow, world_starts
from rantzer_envs.audit.formation_world import FormationWorld, solve_world_points
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.profile import FloatArray

#: Steps between recorded frames of the drawn flows.
RECORD_EVERY = 4


def _draw_world(ax: Any, w: FormationWorld) -> None:
    from matplotlib.patches import Circle, Rectangle

    zone = np.sqrt(w.spec.repulsion.d + w.inflated**2)
    for c, r, z in zip(w.centers, w.radii, zone):
        ax.add_patch(Circle(tuple(c), r, color="0.45", zorder=2))
        ax.add_patch(Circle(tuple(c), z - w.spec.robot_radius, fill=False, ls=":", lw=0.6, color="0.45", zorder=2))
    if w.arena is not None:
        (x0, y0), (x1, y1) = w.arena
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.2, color="k", zorder=3))
        ax.set_xlim(x0 - 0.2, x1 + 0.2)
        ax.set_ylim(y0 - 0.2, y1 + 0.2)
    if w.goal is not None:
        _draw_team(ax, w.slots, w.spec.edges, "tab:green", 0.5, "goal slots")
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_team(ax: Any, q: FloatArray, edges: Any, color: str, alpha: float, label: str | None) -> None:
    for i, j in edges:
        ax.plot([q[i, 0], q[j, 0]], [q[i, 1], q[j, 1]], color=color, lw=0.8, alpha=alpha, zorder=4)
    ax.scatter(q[:, 0], q[:, 1], s=14, color=color, alpha=alpha, zorder=5, label=label)


def _panel(ax: Any, w: FormationWorld, k_f: float, starts: FloatArray, title: str) -> tuple[int, int]:
    """Flows from ``starts`` at ``k_f``; the certified spurious minima where they stall marked (x). Returns
    ``(reached, certified minima marked)``."""
    _draw_world(ax, w)
    result = world_flow(w, k_f, starts, record_every=RECORD_EVERY)
    assert result.trajectory is not None
    traj = result.trajectory
    for b in range(len(starts)):
        ok = result.outcome[b] == FlowOutcome.CONVERGED
        color = "tab:blue" if ok else "tab:red"
        for i in range(w.num_robots):
            ax.plot(traj[:, b, i, 0], traj[:, b, i, 1], color=color, lw=0.6, alpha=0.7, zorder=3)
        _draw_team(ax, result.final[b], w.spec.edges, color, 0.9, None)
    stalled = result.final[result.outcome != FlowOutcome.CONVERGED]
    minima = [p for p in solve_world_points(w, k_f, stalled) if p.spurious_minimum] if len(stalled) else []
    for p in minima:
        ax.scatter(p.q[:, 0], p.q[:, 1], marker="x", s=30, color="k", zorder=6)
    reached = int(np.sum(result.outcome == FlowOutcome.CONVERGED))
    ax.set_title(f"{title}: {reached}/{len(starts)} reach the goal", fontsize=8)
    return reached, len(minima)


def plot_world_panels(
    panels: list[tuple[FormationWorld, FloatArray, float, str]], path: Path, *, dpi: int = 90, width: float = 4.2
) -> list[tuple[int, int]]:
    """One panel (stacked) per ``(world, starts, k_f, title)``: the flows from ``starts`` ``(B, N, 2)`` at ``k_f``
    (blue: reached the target, red: did not), the certified spurious minima where they stall (x), the obstacles
    with their zones (dotted), the walls and the goal slots (green). Returns ``(reached, minima marked)`` per
    panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    heights = []
    for world, *_ in panels:
        (x0, y0), (x1, y1) = world.arena if world.arena is not None else ((0.0, 0.0), (4.0, 3.0))
        heights.append(width * (y1 - y0) / max(x1 - x0, 1e-9) + 0.35)
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(width, sum(heights)), dpi=dpi, squeeze=False, gridspec_kw={"height_ratios": heights}
    )
    out = [_panel(axes[k, 0], w, g, q, t) for k, (w, q, g, t) in enumerate(panels)]
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return out


def plot_world_report(report: WorldReport, path: Path, *, starts: FloatArray | None = None, dpi: int = 90) -> None:
    """:func:`plot_world_panels` at the audited gain and, when finite, the safe gain, from ``starts`` (default: the
    first six basin starts, else four formed starts)."""
    if starts is None:
        if report.basins is not None:
            starts = report.basins.starts[:6]
        else:
            starts = world_starts(report.world, 4, np.random.default_rng(0))
    bound = report.paper_bound
    panels = [(report.gain, f"k_f = {report.gain / bound:.3g} x bound (11)")]
    if report.safe is not None and np.isfinite(report.safe.gain):
        panels.append((report.safe.gain, f"safe k_f = {report.safe.gain / bound:.3g} x bound (11)"))
    plot_world_panels([(report.world, starts, g, t) for g, t in panels], path, dpi=dpi)
