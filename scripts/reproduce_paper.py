"""Regenerate the paper's Figures 1 and 2 and a table of its bounds from the package's own code.

Usage: ``python scripts/reproduce_paper.py --out DIR [--fast]``. Writes ``fig1.png``, ``fig2.png``,
``bounds.md`` and ``outcomes.json`` (what each panel shows: trapped / reached / formed, with the
final positions), so a test can check the outcomes and not just the files.

``python scripts/reproduce_paper.py --out DIR --theorem7 [--fast]`` instead puts Theorem 7 on trial
(docs/theory.md, "Formations"): the formation auditor's search over the families of
:mod:`rantzer_envs.audit.theorem7` at 1.1, 10 and 100 x bound (11) (``--fast``: the quick families) and the audit of
the counterexample presets ``trap-square`` and ``trap-random7``, and the goal task among obstacles (a narrow gap's
certified minimum and safe gain, the audit of that world, the gap-trap episodes); writes ``theorem7.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.audit.flows import formation_flow, navigation_flow
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_formation, gain_bound_single, m1, m2
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.scenes import gap_trap, paper_fig1, paper_fig1_narrow, paper_fig2, paper_fig2_wide
from rantzer_envs.scenes.model import NavScene

NAV_OUTCOME = {FlowOutcome.CONVERGED: "reached", FlowOutcome.STALLED: "trapped", FlowOutcome.UNFINISHED: "unfinished"}


def _nav_panel(scene: NavScene, k_a: float, label: str, fast: bool) -> dict[str, Any]:
    assert scene.start is not None
    result = navigation_flow(scene, k_a, [scene.start], dt=0.05, max_steps=2000 if fast else 6000, record_every=1)
    assert result.trajectory is not None
    traj = result.trajectory[:, 0, :]
    centre_dist = np.linalg.norm(traj[:, None, :] - scene.centers[None, :, :], axis=-1)
    return {
        "label": label,
        "scene": scene.name,
        "k_a": k_a,
        "k_a_over_bound": k_a / gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius),
        "outcome": NAV_OUTCOME[FlowOutcome(int(result.outcome[0]))],
        "final": result.final[0].round(4).tolist(),
        "goal_distance": float(np.linalg.norm(result.final[0] - scene.goal)),
        "min_clearance": float((centre_dist - scene.inflated_radii[None, :]).min()),
        "trajectory": traj,
    }


def figure1(out: Path, fast: bool) -> list[dict[str, Any]]:
    import matplotlib.pyplot as plt

    from rantzer_envs.plotting import draw_nav_scene

    fig1, narrow = paper_fig1(), paper_fig1_narrow()
    bound_narrow = gain_bound_single(narrow.repulsion, narrow.radii, narrow.robot_radius)
    panels = [
        _nav_panel(fig1, 0.02, "paper-fig1, k_a = 0.02 < M m1", fast),
        _nav_panel(fig1, 0.2, "paper-fig1, k_a = 0.2", fast),
        _nav_panel(narrow, 10 * bound_narrow, "paper-fig1-narrow, k_a = 10 M m1", fast),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 4.2), dpi=80 if fast else 110)
    for ax, panel, scene in zip(axes, panels, (fig1, fig1, narrow)):
        draw_nav_scene(ax, scene)
        traj = panel["trajectory"]
        ax.plot(traj[:, 0], traj[:, 1], "-", color="tab:red", lw=1.4, zorder=3)
        ax.plot(*traj[-1], "x", color="tab:red", ms=8, mew=2, zorder=5)
        ax.set_title(f"{panel['label']}\n{panel['outcome']}", fontsize=9)
        ax.set_xlim(-2.5, 2.5)
        ax.set_ylim(-3.4, 3.4)
    fig.suptitle("Figure 1 reproduced: u = -grad phi, quintic bridge", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "fig1.png")
    plt.close(fig)
    return panels


def figure2(out: Path, fast: bool) -> list[dict[str, Any]]:
    import matplotlib.pyplot as plt

    from rantzer_envs.plotting import draw_formation_run

    panels = []
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 4.2), dpi=80 if fast else 110)
    for ax, spec in zip(axes, (paper_fig2(), paper_fig2_wide())):
        assert spec.start is not None
        k_f = PAPER_GAIN_FACTOR * gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
        result = formation_flow(spec, k_f, [spec.start], dt=0.02, max_speed=0.05, max_steps=20000, record_every=1)
        assert result.trajectory is not None
        traj = result.trajectory[:, 0]
        diff = traj[:, :, None, :] - traj[:, None, :, :]
        dist = np.sqrt(np.einsum("tijk,tijk->tij", diff, diff)) + np.eye(spec.num_robots) * 1e9
        min_gap = float(dist.min()) - 2 * spec.robot_radius
        formed = bool(result.outcome[0] == FlowOutcome.CONVERGED) and min_gap > 0
        draw_formation_run(ax, spec, traj)
        ax.set_title(f"{spec.name}: sensing radius {spec.sensing_range:g}\n{'formed' if formed else 'not formed'}")
        panels.append(
            {
                "scene": spec.name,
                "k_f": k_f,
                "outcome": "formed" if formed else "not formed",
                "min_surface_gap": min_gap,
                "final": traj[-1].round(5).tolist(),
            }
        )
    fig.suptitle("Figure 2 reproduced: controller (8) on the corrected square", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "fig2.png")
    plt.close(fig)
    return panels


def bounds_table() -> tuple[str, list[dict[str, Any]]]:
    from rantzer_envs.audit import safe_gain

    rows: list[dict[str, Any]] = []
    lines = ["| scene | m1 | M*m1 (6) | auditor safe gain | m2 | bound (11) |", "|---|---|---|---|---|---|"]
    for scene in (paper_fig1(), paper_fig1_narrow(), gap_trap()):
        row = {
            "scene": scene.name,
            "m1": m1(scene.repulsion, scene.radii, scene.robot_radius),
            "paper_bound": gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius),
            "safe_gain": safe_gain(scene),
        }
        rows.append(row)
        lines.append(f"| {row['scene']} | {row['m1']:.5f} | {row['paper_bound']:.5f} | {row['safe_gain']:.5f} | | |")
    for spec in (paper_fig2(), paper_fig2_wide()):
        row = {
            "scene": spec.name,
            "m2": m2(spec.repulsion, spec.robot_radius),
            "bound_11": gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees),
        }
        rows.append(row)
        lines.append(f"| {row['scene']} | | | | {row['m2']:.5g} | {row['bound_11']:.5g} |")
    return "\n".join(lines) + "\n", rows


def theorem7(out: Path, fast: bool) -> dict[str, Any]:
    """Theorem 7 on trial: the family search and the counterexample presets' audits (docs/theory.md, "Formations")."""
    from rantzer_envs.audit.formation import audit_formation
    from rantzer_envs.audit.formation_search import continue_minimum, minimum_basin
    from rantzer_envs.audit.theorem7 import GAIN_FACTORS, run_trial
    from rantzer_envs.scenes.formations import formation_preset

    trial = run_trial(quick=fast).to_dict()
    presets = []
    for name in ("trap-square", "trap-random7"):
        spec = formation_preset(name)
        bound = gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
        paper = audit_formation(spec, basins=100 if fast else 2000, seed=0)
        assert paper.safe is not None and paper.critical_points is not None and paper.basins is not None
        minima = [p for p in paper.critical_points if p.spurious_minimum]
        basin = minimum_basin(spec, paper.gain, minima[0], samples=32 if fast else 256) if minima else None
        # the minimum followed up the gain by Newton (a direct search at a high gain may miss it)
        continued = {
            f"{f:g}": (lambda p: None if p is None else p.to_dict())(
                continue_minimum(spec, minima[0], paper.gain, f * bound) if minima else None
            )
            for f in GAIN_FACTORS[1:]
        }
        presets.append(
            {
                "scene": name,
                "num_robots": spec.num_robots,
                "edges": [list(e) for e in spec.edges],
                "offsets": [list(c) for c in spec.offsets],
                "bound_11": bound,
                "spurious_minima_at": {
                    f"{f:g}": audit_formation(spec, gain=f * bound, safe_gain=False).spurious_minima
                    for f in GAIN_FACTORS
                },
                "safe_gain": paper.safe.gain,
                "safe_gain_factor": paper.safe.gain / bound,
                "minimum": minima[0].to_dict() if minima else None,
                "continued": continued,
                "basin": None
                if basin is None
                else {"samples": basin.samples, "trapped": basin.trapped, "ci": list(basin.ci), "radius": basin.radius},
                "random_trapped_fraction": paper.basins.fraction,
                "random_trapped_ci": list(paper.basins.ci),
                "random_samples": paper.basins.samples,
            }
        )
    worlds = goal_worlds(fast)
    result = {"trial": trial, "presets": presets, "goal_worlds": worlds}
    (out / "theorem7.json").write_text(json.dumps(result, indent=2), encoding="utf-8")
    print(
        f"Theorem 7 | searched {trial['specs']} formations x gains {trial['gain_factors']} x bound (11), "
        f"{trial['starts']} starts: {trial['critical_points']}"
    )
    for c in trial["counterexamples"]:
        eig = c["minimum"]["eigenvalues"]
        print(
            f"  counterexample {c['scene']} (N={c['num_robots']}, {c['family']}) at {c['factor']:g} x bound (11): "
            f"lambda_min {eig[0]:.4g}, basin {c['basin_trapped']}/{c['basin_samples']}, "
            f"safe k_f {c['safe_gain_factor']:.4g} x bound (11)"
        )
    for p in presets:
        alive = [f for f, c in p["continued"].items() if c is not None]
        print(
            f"  preset {p['scene']}: minima found at {p['spurious_minima_at']} x bound (11), continued to {alive}, "
            f"safe k_f {p['safe_gain_factor']:.4g} x "
            f"bound (11); trapped {p['random_trapped_fraction']:.4f} {p['random_trapped_ci']} of "
            f"{p['random_samples']} random starts"
        )
    gap, audit = worlds["narrow_gap"], worlds["audit"]
    eig = gap["minimum"]["eigenvalues"] if gap["minimum"] else []
    print(
        f"  goal task, line of {gap['num_robots']} at a narrow gap: flow {gap['flow_outcome']} at the paper gain, "
        f"certified minimum lambda_min {eig[0] if eig else float('nan'):.4g}, safe k_f of the start "
        f"{gap['start_safe_gain_factor']:.4g} x bound (11); wide gap: {gap['wide_gap_flow_outcome']}"
    )
    print(
        f"  goal task audit: {audit['critical_points']} critical points, {audit['spurious_minima']} certified minima, "
        f"safe k_f {audit['safe_gain']:.4g}, trapped {audit['trapped_fraction']:.4f} {audit['trapped_ci']} of "
        f"{audit['samples']} formed starts ({audit['seconds']:.1f} s)"
    )
    print(
        f"  gap-trap episodes: {worlds['gap_trap_episodes']['count']}, safe k_f "
        f"{[round(f, 3) for f in worlds['gap_trap_episodes']['safe_gain_factors']]} x bound (11)"
    )
    return result


def goal_worlds(fast: bool) -> dict[str, Any]:
    """The formation auditor among obstacles (docs/theory.md, "A formation sent to a goal"): a line of four robots
    in front of a narrow gap (a certified spurious minimum at the paper gain, the safe gain of its start, the same
    team through a wide gap), the audit of that world, and the trap generator's episodes."""
    from rantzer_envs.audit.formation_episodes import gap_trap_episodes, row_gap_world, verify_world_start
    from rantzer_envs.audit.formation_goal import audit_world, world_bounds, world_flow
    from rantzer_envs.audit.formation_world import solve_world_points
    from rantzer_envs.scenes import formations as fp

    world, start = row_gap_world(fp.line(4), 0.1, goal_ratio=0.1, obstacle_radius=0.2)
    bound = world_bounds(world)[0]
    paper = PAPER_GAIN_FACTOR * bound
    flow = world_flow(world, paper, start[None])
    minima = [p for p in solve_world_points(world, paper, flow.final) if p.spurious_minimum]
    _, safe = verify_world_start(world, start, paper)
    wide, wide_start = row_gap_world(fp.line(4), 1.5, goal_ratio=0.1, obstacle_radius=0.2)
    wide_flow = world_flow(wide, paper, wide_start[None])
    t0 = time.perf_counter()
    report = audit_world(world, basins=50, seed=0)
    seconds = time.perf_counter() - t0
    data = report.to_dict()
    t0 = time.perf_counter()
    episodes = gap_trap_episodes(2 if fast else 8, seed=0)
    gen_seconds = time.perf_counter() - t0
    return {
        "narrow_gap": {
            "num_robots": world.num_robots,
            "num_obstacles": int(world.centers.shape[0]),
            "bound_11": bound,
            "paper_gain": paper,
            "goal_gain": world.goal_gain(paper),
            "flow_outcome": FlowOutcome(int(flow.outcome[0])).name.lower(),
            "minimum": minima[0].to_dict() if minima else None,
            "start_safe_gain": safe,
            "start_safe_gain_factor": None if safe is None else safe / bound,
            "wide_gap_flow_outcome": FlowOutcome(int(wide_flow.outcome[0])).name.lower(),
        },
        "audit": {
            "seconds": seconds,
            "critical_points": len(data["critical_points"]),
            "spurious_minima": data["spurious_minima"],
            "kinds": {k: sum(c["kind"] == k for c in data["critical_points"]) for k in ("minimum", "saddle")},
            "safe_gain": data["safe_gain"],
            "safe_gain_bracket": data["safe_gain_bracket"],
            "trapped_fraction": data["trapped_fraction"],
            "trapped_ci": data["trapped_ci"],
            "samples": data["samples"],
        },
        "gap_trap_episodes": {
            "count": len(episodes),
            "seconds": gen_seconds,
            "names": [e.name for e in episodes],
            "safe_gain_factors": [e.safe_gain * PAPER_GAIN_FACTOR / e.paper_gain for e in episodes],
            "verified_at": "1.1 x safe gain",
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output directory (created)")
    parser.add_argument("--fast", action="store_true", help="lower resolution and step budget (for tests)")
    parser.add_argument("--theorem7", action="store_true", help="put Theorem 7 on trial instead (theorem7.json)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.theorem7:
        theorem7(args.out, args.fast)
        print(f"wrote {args.out}/theorem7.json in {time.perf_counter() - t0:.1f} s")
        return 0
    fig1 = figure1(args.out, args.fast)
    fig2 = figure2(args.out, args.fast)
    table, rows = bounds_table()
    (args.out / "bounds.md").write_text(table, encoding="utf-8")
    outcomes = {
        "figure1": [{k: v for k, v in p.items() if k != "trajectory"} for p in fig1],
        "figure2": fig2,
        "bounds": rows,
    }
    (args.out / "outcomes.json").write_text(json.dumps(outcomes, indent=2), encoding="utf-8")
    print(table)
    for p in fig1:
        print(f"Figure 1 | {p['label']}: {p['outcome']} at {p['final']}")
    for p in fig2:
        print(f"Figure 2 | {p['scene']}: {p['outcome']} (min surface gap {p['min_surface_gap']:.2e})")
    print(f"wrote {args.out}/fig1.png, fig2.png, bounds.md, outcomes.json in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
