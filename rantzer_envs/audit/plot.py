"""Figures of an audit (matplotlib, imported lazily): phi contours, critical points, zones, trapped starts."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.audit.basins import start_region
from rantzer_envs.audit.formation import FormationReport, start_box
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.audit.report import AuditReport
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.scenes.model import FormationSpec, NavScene

_STYLE = {
    "minimum": {"marker": "o", "color": "red", "label": "spurious minimum"},
    "saddle": {"marker": "x", "color": "darkorange", "label": "saddle"},
    "maximum": {"marker": "^", "color": "purple", "label": "maximum"},
}


def _zoom_window(scene: NavScene, report: AuditReport, geo: AuditGeometry) -> tuple[np.ndarray, float] | None:
    """Centre and half-width of a window on the narrowest gap and its spurious minima, if any gap.

    On a map, the window looks at the cluster that traps at the highest gain among those that trap at
    the audited gain (else at the whole scene's narrowest gap).
    """
    pairs = geo.pairs
    if not pairs:
        return None
    trapping = [c for c in report.clusters if c.traps]
    focus = max(trapping, key=lambda c: c.safe_gain).cluster if trapping else None
    if focus is not None:
        pairs = [(i, j) for i, j in pairs if geo.labels[i] == focus]
    c, big_r = scene.centers, scene.inflated_radii
    gaps = [float(np.linalg.norm(c[i] - c[j]) - big_r[i] - big_r[j]) for i, j in pairs]
    i, j = pairs[int(np.argmin(gaps))]
    u = (c[j] - c[i]) / np.linalg.norm(c[j] - c[i])
    mid = c[i] + u * (big_r[i] + min(gaps) / 2)
    mins = np.array([p.q for p in report.critical_points if p.spurious_minimum]).reshape(-1, 2)
    if focus is not None and mins.size:
        mins = mins[geo.cluster_of(mins) == focus]
    reach = max([float(np.linalg.norm(m - mid)) for m in mins], default=0.0)
    half = max(0.15, 1.4 * reach, 3.0 * min(gaps))
    if len(scene.obstacles) > 50:  # on a map, show the two discs of the gap whole
        half = max(half, 1.2 * float(max(big_r[i], big_r[j])))
    return mid, half


def _draw_obstacles(ax: Any, scene: NavScene, report: AuditReport, geo: AuditGeometry, lo: Any, hi: Any) -> None:
    """Discs and dashed zones inside the window as two collections; the discs whose zones hold a spurious
    minimum in red, each spurious minimum ringed and labelled with its cluster's safe gain."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    z = scene.zone_radii()
    seen = np.all((scene.centers + z[:, None] >= lo) & (scene.centers - z[:, None] <= hi), axis=1)
    mins = np.array([p.q for p in report.critical_points if p.spurious_minimum]).reshape(-1, 2)
    holding = np.zeros(len(scene.obstacles), dtype=bool)
    if mins.size:
        holding = np.any(scene.betas(mins) < scene.repulsion.d, axis=0)
    idx = np.flatnonzero(seen)
    many = idx.size > 200
    discs = [Circle(tuple(scene.centers[n]), scene.inflated_radii[n]) for n in idx]
    colours = ["indianred" if holding[n] else "0.55" for n in idx]
    ax.add_collection(PatchCollection(discs, facecolors=colours, edgecolors="none", zorder=2))
    zones = [Circle(tuple(scene.centers[n]), z[n]) for n in idx]
    ax.add_collection(
        PatchCollection(zones, facecolors="none", edgecolors="0.35", linestyles="--", linewidths=0.3 if many else 0.7)
    )
    if not many or not mins.size:
        return
    sups = {c.cluster: c.safe_gain for c in report.clusters}
    ax.scatter(mins[:, 0], mins[:, 1], s=260, facecolors="none", edgecolors="red", linewidths=1.5, zorder=6)
    for m, cluster in list(zip(mins, geo.cluster_of(mins)))[:12]:
        if cluster >= 0 and np.all(m >= lo) and np.all(m <= hi):
            label = f"cluster {cluster}: traps up to k_a={sups.get(int(cluster), float('nan')):.3g}"
            ax.annotate(label, m, xytext=(8, 8), textcoords="offset points", fontsize=7, color="darkred", zorder=7)


def _draw_scene(ax: Any, scene: NavScene, report: AuditReport, geo: AuditGeometry, lo: Any, hi: Any) -> None:
    xs = np.linspace(lo[0], hi[0], 300)
    ys = np.linspace(lo[1], hi[1], 300)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        values = geo.field.value(grid.reshape(-1, 2), np.full(grid.shape[0] * grid.shape[1], report.gain))
        values = values.reshape(grid.shape[:2])
        finite = np.isfinite(values)
        base = float(np.min(values[finite])) if finite.any() else 0.0
        level = np.where(finite, np.log10(np.where(finite, values, base) - base + 1e-4), np.nan)
    levels = np.unique(np.nanquantile(level, np.linspace(0.01, 0.99, 32))) if finite.any() else 10
    ax.contour(xs, ys, level, levels=levels, cmap="viridis", linewidths=0.6)
    _draw_obstacles(ax, scene, report, geo, lo, hi)
    if report.basins is not None:
        trapped = report.basins.starts[report.basins.trapped]
        ax.scatter(trapped[:, 0], trapped[:, 1], s=6, color="crimson", alpha=0.5, lw=0, zorder=1, label="trapped start")
    ax.plot(*scene.goal, marker="*", ms=14, color="limegreen", mec="k", zorder=4, ls="", label="goal q*")
    many = len(report.critical_points) > 100
    for kind, style in _STYLE.items():
        pts = np.array([p.q for p in report.critical_points if p.kind == kind and not p.is_goal]).reshape(-1, 2)
        if pts.size:
            ax.scatter(
                pts[:, 0],
                pts[:, 1],
                marker=style["marker"],
                color=style["color"],
                s=40 if kind == "minimum" or not many else 6,
                linewidths=0.5 if many and kind != "minimum" else None,
                zorder=5 if kind != "minimum" else 6,
                label=style["label"],
                edgecolors="k" if kind == "minimum" else None,
            )
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def _plot_navigation(scene: NavScene, report: AuditReport, path: Path, dpi: int) -> None:
    import matplotlib.pyplot as plt

    geo = AuditGeometry.of(scene)
    zoom = _zoom_window(scene, report, geo)
    fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(13 if zoom else 7, 6.5), squeeze=False)
    lo, hi = start_region(scene)
    _draw_scene(axes[0, 0], scene, report, geo, lo, hi)
    title = f"{scene.name}: k_a = {report.gain:.4g}, safe gain = {report.safe_gain:.4g}"
    if len(scene.obstacles) > 50:
        traps = sum(c.traps for c in report.clusters)
        title += f"\n{len(scene.obstacles)} obstacles, {len(report.clusters)} clusters, {traps} trapping"
    axes[0, 0].set_title(title, fontsize=9)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    if zoom:
        mid, half = zoom
        _draw_scene(axes[0, 1], scene, report, geo, mid - half, mid + half)
        trapping = any(c.traps for c in report.clusters)
        axes[0, 1].set_title("trapping cluster at its narrowest gap" if trapping else "narrowest gap", fontsize=9)
    fig.suptitle(report.verdict, fontsize=8, wrap=True)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def _plot_formation(spec: FormationSpec, report: FormationReport, path: Path, dpi: int) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 6.5))
    for i, j in spec.edges:
        ax.plot(*zip(spec.desired[i], spec.desired[j]), color="0.4", lw=1)
    for p in spec.desired:
        ax.add_patch(plt.Circle(tuple(p), spec.robot_radius, color="royalblue", zorder=3))
        ax.add_patch(plt.Circle(tuple(p), spec.sensing_range, fill=False, ls="--", lw=0.6, color="0.4"))
    if report.basins is not None:
        centroid = report.basins.starts.mean(axis=1)
        failed = report.basins.outcome != FlowOutcome.CONVERGED
        ok, bad = centroid[~failed], centroid[failed]
        ax.scatter(ok[:, 0], ok[:, 1], s=4, color="seagreen", alpha=0.4, lw=0, label="start centroid: reached")
        ax.scatter(bad[:, 0], bad[:, 1], s=10, color="crimson", lw=0, label="start centroid: failed")
        ax.legend(fontsize=8)
    lo, hi = start_box(spec)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_title(f"{spec.name}: k_f = {report.gain:.4g}, bound (11) = {report.paper_bound:.4g}")
    fig.suptitle(report.verdict, fontsize=8, wrap=True)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def plot_report(
    scene: NavScene | FormationSpec, report: AuditReport | FormationReport, path: str | Path, *, dpi: int = 110
) -> Path:
    """Write the figure of ``report`` to ``path`` (PNG, ``dpi`` dots per inch) and return the path."""
    import matplotlib

    if matplotlib.get_backend().lower() not in {"agg", "png"}:
        matplotlib.use("Agg")
    out = Path(path)
    if isinstance(scene, NavScene) and isinstance(report, AuditReport):
        _plot_navigation(scene, report, out, dpi)
    elif isinstance(scene, FormationSpec) and isinstance(report, FormationReport):
        _plot_formation(scene, report, out, dpi)
    else:
        raise ValueError(f"plot: report of type {type(report).__name__} does not match scene {scene!r}")
    return out
