"""The plots of ``rantzer bench`` (matplotlib, the ``render`` extra): trajectories per suite and the gain sweep."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.bench.metrics import EpisodeResult

#: The line printed instead of the plots when matplotlib is missing.
NO_MATPLOTLIB = "plots skipped: matplotlib is not installed (pip install 'rantzer-envs[render]' adds them)"


def plots_available() -> bool:
    """Whether matplotlib can be imported."""
    try:
        import matplotlib.figure  # noqa: F401
    except ImportError:
        return False
    return True


OUTCOME_MARKERS = {"success": "*", "collision": "X", "stalled": "s", "timeout": "d"}


def plot_trajectories(
    episodes: Sequence[tuple[Any, dict[str, tuple[EpisodeResult, np.ndarray]]]],
    path: Path,
    *,
    title: str,
) -> None:
    """Figure-1-style panels: one per navigation scene with every policy's path overlaid (marker by
    outcome); one per formation episode and policy (robots, graph and sensing discs).

    ``episodes`` holds ``(scene, {policy: (result, trajectory (T, 2) or (T, N, 2))})`` per scene.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from rantzer_envs.plotting import draw_formation_run, draw_nav_scene
    from rantzer_envs.scenes.model import NavScene

    panels = []
    for scene, runs in episodes:
        if isinstance(scene, NavScene):
            panels.append((scene, runs))
        else:  # a formation run is drawn alone: its colours are the robots'
            panels += [(scene, {policy: run}) for policy, run in runs.items()]
    n = len(panels)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4.2 * cols, 4.2 * rows), dpi=90)
    axes = fig.subplots(rows, cols, squeeze=False)
    nav = [runs for scene, runs in panels if isinstance(scene, NavScene)]
    policies = list(dict.fromkeys(p for runs in nav for p in runs))
    colors = {p: f"C{k % 10}" for k, p in enumerate(policies)}
    # paths of several policies often coincide: wide solid lines under narrower dashed ones
    styles = {p: (("-", "--", "-.", ":")[k % 4], max(0.8, 2.6 - 0.5 * k)) for k, p in enumerate(policies)}
    for ax, (scene, runs) in zip(axes.flat, panels):
        some = next(iter(runs.values()))[0]
        if isinstance(scene, NavScene):
            draw_nav_scene(ax, scene)
            for policy, (result, traj) in runs.items():
                ls, lw = styles[policy]
                ax.plot(traj[:, 0], traj[:, 1], ls, lw=lw, color=colors[policy], zorder=3, label=policy)
                ax.plot(*traj[-1], OUTCOME_MARKERS[result.outcome], ms=8, color=colors[policy], zorder=5)
            ax.set_title(f"{scene.name}, seed {some.seed}", fontsize=9)
        else:
            draw_formation_run(ax, scene, next(iter(runs.values()))[1])
            label = some.policy if len(some.policy) <= 40 else "..." + some.policy[-37:]
            ax.set_title(f"{scene.name}, seed {some.seed}: {label} ({some.outcome})", fontsize=8)
    for ax in axes.flat[n:]:
        ax.set_axis_off()
    bottom = 0.0
    if policies:
        handles = [Line2D([], [], color=colors[p], ls=styles[p][0], lw=styles[p][1]) for p in policies]
        handles += [Line2D([], [], ls="", marker=m, color="0.2") for m in OUTCOME_MARKERS.values()]
        labels = policies + list(OUTCOME_MARKERS)
        fig.legend(handles, labels, loc="lower center", ncol=min(6, len(handles)), fontsize=8)
        bottom = 0.06 + 0.02 * (len(handles) // 6)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 0.97))
    fig.savefig(path)


def plot_sweep(sweep: dict[str, Any], path: Path) -> None:
    """Success rate against ``k_a / (M m1)``, with the paper bound (1) and each scene's safe gain marked."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), dpi=100)
    ax = fig.subplots()
    factors = np.asarray(sweep["factors"], dtype=np.float64)
    for k, curve in enumerate(sweep["curves"]):
        color = f"C{k % 10}"
        rates = np.array([np.nan if v is None else v for v in curve["success_rate"]], dtype=np.float64)
        lo = np.array([np.nan if c[0] is None else c[0] for c in curve["ci"]], dtype=np.float64)
        hi = np.array([np.nan if c[1] is None else c[1] for c in curve["ci"]], dtype=np.float64)
        ax.plot(factors, rates, "o-", color=color, label=f"{curve['label']} (n={curve['episodes']})")
        if curve["episodes"] >= 5:  # a band over one or two episodes would only hide the curves
            ax.fill_between(factors, lo, hi, color=color, alpha=0.15)
        safe = curve.get("safe_ratio")
        if safe is not None and math.isfinite(safe):
            ax.axvline(safe, color=color, ls=":", lw=1.2)
            ax.annotate("safe gain", (safe, 0.03 + 0.08 * k), color=color, fontsize=8, rotation=90)
    ax.axvline(1.0, color="k", ls="--", lw=1.0, label="paper bound k_a = M m1")
    ax.set_xscale("log" if factors.min() > 0 and factors.max() / factors.min() > 20 else "linear")
    ax.set_xlabel("k_a / (M m1)")
    ax.set_ylabel("success rate (Wilson 95% band when n >= 5)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    ax.set_title("analytic controller: success against the gain", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
