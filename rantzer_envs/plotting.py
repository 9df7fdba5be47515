"""Matplotlib drawing of scenes and formations (imported lazily: needs the ``render`` extra)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rantzer_envs.scenes.model import FormationSpec, NavScene


def draw_nav_scene(ax: Any, scene: NavScene, *, zones: bool = True, start: ArrayLike | None = None) -> None:
    """Obstacles (grey), repulsion zones ``beta_o < d`` (dashed), goal (circle) and start (triangle).

    Parameters
    ----------
    ax : matplotlib Axes
    scene : NavScene
    zones : bool
        Draw the repulsion zones, circles of radius ``sqrt(d + R_o^2)``.
    start : array_like of shape (2,), optional
        Start marker instead of ``scene.start``.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from rantzer_envs.scenes import paper_fig1
    >>> fig, ax = plt.subplots()
    >>> draw_nav_scene(ax, paper_fig1())
    >>> len(ax.patches)  # three obstacles and their three repulsion zones
    6
    >>> plt.close(fig)
    """
    from matplotlib.patches import Circle

    for c, r, z in zip(scene.centers, scene.radii, scene.zone_radii()):
        ax.add_patch(Circle(tuple(c), r, color="0.55", zorder=2))
        if zones:
            ax.add_patch(Circle(tuple(c), z, fill=False, ls="--", lw=0.6, color="0.4", zorder=1))
    ax.plot(*scene.goal, "o", ms=7, mfc="none", mec="tab:green", mew=1.6, zorder=4)
    s = scene.start if start is None else start
    if s is not None:
        ax.plot(*np.asarray(s), "^", ms=7, color="tab:blue", zorder=4)
    ax.set_aspect("equal")
    if scene.arena is not None:
        (x0, y0), (x1, y1) = scene.arena
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)


def draw_formation_run(ax: Any, spec: FormationSpec, trajectory: ArrayLike, *, sensing: bool = True) -> None:
    """Trajectories ``(T, N, 2)`` of a formation run: A_i start, T_i end, final graph, sensing discs.

    Parameters
    ----------
    ax : matplotlib Axes
    spec : FormationSpec
    trajectory : array_like of shape (T, N, 2)
        Positions of the ``N`` robots at ``T`` times (at least the start and the end).
    sensing : bool
        Draw each robot's sensing disc at its final position.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> import numpy as np
    >>> from rantzer_envs.scenes import paper_fig2
    >>> spec = paper_fig2()
    >>> fig, ax = plt.subplots()
    >>> draw_formation_run(ax, spec, np.stack([spec.start, spec.desired]))
    >>> len(ax.lines)  # one path per robot and one segment per edge
    8
    >>> plt.close(fig)
    """
    from matplotlib.patches import Circle

    traj = np.asarray(trajectory, dtype=np.float64)
    start, end = traj[0], traj[-1]
    colors = [f"C{k % 10}" for k in range(spec.num_robots)]
    for k in range(spec.num_robots):
        ax.plot(traj[:, k, 0], traj[:, k, 1], "-", lw=1.0, color=colors[k])
        ax.add_patch(Circle(tuple(end[k]), spec.robot_radius, color=colors[k], zorder=3))
        ax.add_patch(Circle(tuple(start[k]), spec.robot_radius, fill=False, color=colors[k], zorder=3))
        if sensing:
            ax.add_patch(Circle(tuple(end[k]), spec.sensing_range, fill=False, ls=":", lw=0.6, color=colors[k]))
        ax.annotate(f"A{k + 1}", start[k], textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.annotate(f"T{k + 1}", end[k], textcoords="offset points", xytext=(4, -9), fontsize=7)
    for i, j in spec.edges:
        ax.plot([end[i, 0], end[j, 0]], [end[i, 1], end[j, 1]], "-", lw=0.8, color="0.3", zorder=2)
    ax.set_aspect("equal")
