"""``rantzer audit SCENE [--gain K] [--basins N] [--seed S] [--offset L] [--json] [--plot FILE]``; a formation
among obstacles: ``rantzer audit FORMATION --scene SCENE [--task shape|goal] [--goal X,Y] [--goal-ratio R]``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.audit.formation import FormationReport, audit_formation
from rantzer_envs.audit.formation_goal import WorldReport, audit_world
from rantzer_envs.audit.formation_world import FormationWorld
from rantzer_envs.audit.report import AuditReport, audit_scene
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR
from rantzer_envs.scenes.io import load_formation
from rantzer_envs.scenes.model import FormationSpec, NavScene
from rantzer_envs.scenes.offset import offset_scene
from rantzer_envs.scenes.presets import NAV_PRESETS, nav_scene


def _formation_presets() -> tuple[str, ...]:
    try:
        from rantzer_envs.scenes.formations import FORMATION_PRESETS
    except ImportError:  # the generic presets are optional; the paper's two always exist
        return ("paper-fig2", "paper-fig2-wide")
    return tuple(FORMATION_PRESETS)


def _formation_preset(name: str) -> FormationSpec:
    try:
        from rantzer_envs.scenes.formations import formation_preset
    except ImportError:
        from rantzer_envs.scenes.presets import paper_fig2, paper_fig2_wide

        return {"paper-fig2": paper_fig2, "paper-fig2-wide": paper_fig2_wide}[name]()
    return formation_preset(name)


def _is_formation_file(path: Path) -> bool:
    """True when the file parses as a mapping with an ``edges`` key (a formation, not a scene)."""
    import json

    import yaml

    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (OSError, ValueError, yaml.YAMLError):
        return False  # the scene loader reports the problem
    return isinstance(data, dict) and "edges" in data


def resolve_scene(spec: str) -> NavScene | FormationSpec:
    """A navigation preset, a formation preset, or a scene/formation file."""
    if spec in NAV_PRESETS:
        return nav_scene(spec)
    formations = _formation_presets()
    if spec in formations:
        return _formation_preset(spec)
    path = Path(spec)
    if path.suffix.lower() in {".yaml", ".yml", ".json"} or path.exists():
        return load_formation(path) if _is_formation_file(path) else nav_scene(path)
    raise ValueError(
        f"scene={spec!r}: not a preset (navigation: {', '.join(sorted(NAV_PRESETS))}; formation: "
        f"{', '.join(formations)}) nor a scene file (.yaml/.yml/.json)"
    )


def _basins(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--basins={text!r}: must be an integer >= 0") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--basins={text!r}: must be an integer >= 0")
    return value


def _positive_number(option: str) -> Callable[[str], float]:
    """An argparse ``type`` for ``option``: a finite number > 0 (the error names the option)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option}={text!r}: must be a number > 0") from None
        if not 0 < value < float("inf"):
            raise argparse.ArgumentTypeError(f"{option}={text!r}: must be a finite number > 0")
        return value

    return parse


_gain = _positive_number("--gain")
_offset = _positive_number("--offset")


def _goal(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--goal={text!r}: must be two numbers X,Y") from None
    if not all(abs(v) < float("inf") for v in (x, y)):
        raise argparse.ArgumentTypeError(f"--goal={text!r}: must be finite")
    return x, y


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``audit``."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "audit",
        help="spurious minima, safe gain and trapped fraction of a scene",
        description="Audit a navigation scene (or a formation) for convergence of the analytic controller.",
    )
    parser.add_argument("scene", metavar="SCENE", help="preset name or scene/formation file (.yaml/.yml/.json)")
    parser.add_argument(
        "--gain",
        type=_gain,
        default=None,
        help=f"k_a (k_f for formations); default {PAPER_GAIN_FACTOR:g} x paper bound",
    )
    parser.add_argument("--basins", type=_basins, default=0, metavar="N", help="integrate N uniform random starts")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    parser.add_argument(
        "--offset",
        type=_offset,
        default=None,
        metavar="L",
        help="audit the offset point p = q + L e(theta) of a unicycle: obstacle radii inflated by L",
    )
    parser.add_argument(
        "--scene",
        dest="scene_file",
        default=None,
        metavar="SCENE",
        help="formation only: the obstacles and arena walls of a navigation preset or scene file (formation_v1)",
    )
    parser.add_argument(
        "--task",
        choices=("shape", "goal"),
        default=None,
        help="formation with --scene or --goal: reach the shape anywhere, or the goal slots q* + c_i (default goal)",
    )
    parser.add_argument(
        "--goal", type=_goal, default=None, metavar="X,Y", help="the goal q* of the goal task (default: the scene's)"
    )
    parser.add_argument(
        "--goal-ratio", type=_gain, default=1.0, metavar="R", help="k_g / k_f of the goal task (default 1)"
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--plot", type=Path, default=None, metavar="FILE", help="write a PNG figure")
    return parser


def _print_formation_points(points: list[dict[str, Any]], world: bool = False) -> None:
    print(f"critical_points: {len(points)}" + (" (in R^2N)" if world else " (modulo translation)"))
    for c in points:
        target = c["at_target"] if world else c["at_formation"]
        tag = " (spurious minimum, certified)" if c["spurious_minimum"] else (" (target)" if target else "")
        eig = ", ".join(f"{v:.4g}" for v in c["eigenvalues"][:6]) + (", ..." if len(c["eigenvalues"]) > 6 else "")
        err = c["target_error"] if world else c["formation_error"]
        near = f" obstacles={c['obstacles']}" if world and c["obstacles"] else ""
        print(f"  {c['kind']:<10} phi={c['phi']:.6g} error={err:.4g} eig=({eig}){near}{tag}")
        if c["spurious_minimum"]:
            print("    q=" + " ".join(f"({x:+.4f},{y:+.4f})" for x, y in c["q"]))


def _print_text(report: AuditReport | FormationReport | WorldReport) -> None:
    data = report.to_dict()
    for key, value in data.items():
        if key == "critical_points" and isinstance(report, (FormationReport, WorldReport)):
            _print_formation_points(value, isinstance(report, WorldReport))
        elif key == "critical_points":
            print(f"critical_points: {len(value)}")
            for c in value:
                goal = " (goal)" if c["is_goal"] else ""
                q = ", ".join(f"{v:+.6f}" for v in c["q"])
                eig = ", ".join(f"{v:.4g}" for v in c["eigenvalues"])
                print(f"  {c['kind']:<8} q=({q}) eig=({eig}) phi={c['phi']:.6g}{goal}")
        elif key == "clusters":
            print(f"clusters: {len(value)} (of two or more obstacles with overlapping zones)")
            for c in value:
                traps = "TRAPS" if c["traps"] else "safe"
                starts = f", {c['trapped_starts']} trapped starts" if "trapped_starts" in c else ""
                print(
                    f"  cluster {c['cluster']}: {len(c['obstacles'])} obstacles, safe gain {c['safe_gain']:.6g}, "
                    f"{c['spurious_minima']} spurious minima ({traps}){starts}"
                )
        else:
            print(f"{key}: {value}")


def run(args: argparse.Namespace) -> int:
    """Run the audit and print it; 0 on success."""
    scene = resolve_scene(args.scene)
    world_args = [getattr(args, "scene_file", None), getattr(args, "task", None), getattr(args, "goal", None)]
    if any(v is not None for v in world_args) or getattr(args, "goal_ratio", 1.0) != 1.0:
        return _run_world(args, scene)
    if getattr(args, "offset", None) is not None:
        if isinstance(scene, FormationSpec):
            raise ValueError(f"--offset={args.offset}: applies to a navigation scene, not to a formation")
        scene = offset_scene(scene, args.offset)
    report: AuditReport | FormationReport | WorldReport
    if isinstance(scene, FormationSpec):
        report = audit_formation(
            scene, gain=args.gain, basins=args.basins, seed=args.seed, progress=sys.stderr.isatty()
        )
    else:
        report = audit_scene(scene, gain=args.gain, basins=args.basins, seed=args.seed, progress=sys.stderr.isatty())
    if args.plot is not None:
        from rantzer_envs.audit.plot import plot_report

        plot_report(scene, report, args.plot)
    if args.json:
        print(report.to_json())
    else:
        _print_text(report)
    return 0


def formation_world(
    spec: FormationSpec, scene: str | None, task: str | None, goal: tuple[float, float] | None, goal_ratio: float
) -> FormationWorld:
    """The world of ``rantzer audit FORMATION --scene ... --task ... --goal ...`` (``ValueError`` on bad input)."""
    task = task or "goal"
    if task == "shape" and goal is not None:
        raise ValueError(f"--goal={goal}: only --task goal has a goal")
    if scene is None:
        if task == "shape":
            raise ValueError("--task shape: needs --scene (the shape task without obstacles is the plain audit)")
        if goal is None:
            raise ValueError("--task goal: needs --goal X,Y or a --scene whose goal it takes")
        return FormationWorld(
            spec=spec,
            centers=np.zeros((0, 2)),
            radii=np.zeros(0),
            arena=spec.arena,
            goal=goal,
            goal_ratio=goal_ratio,
            name=spec.name,
        )
    world = resolve_scene(scene)
    if not isinstance(world, NavScene):
        raise ValueError(f"--scene={scene!r}: must be a navigation preset or scene file (obstacles and walls)")
    return FormationWorld.from_scene(spec, world, goal=goal, task=task, goal_ratio=goal_ratio)


def _run_world(args: argparse.Namespace, spec: NavScene | FormationSpec) -> int:
    if not isinstance(spec, FormationSpec):
        raise ValueError(f"scene={args.scene!r}: --scene, --task, --goal and --goal-ratio apply to a formation")
    if getattr(args, "offset", None) is not None:
        raise ValueError(f"--offset={args.offset}: applies to a navigation scene, not to a formation")
    world = formation_world(spec, args.scene_file, args.task, args.goal, args.goal_ratio)
    report = audit_world(world, gain=args.gain, basins=args.basins, seed=args.seed, progress=sys.stderr.isatty())
    if args.plot is not None:
        from rantzer_envs.audit.plot_world import plot_world_report

        plot_world_report(report, args.plot)
    if args.json:
        print(report.to_json())
    else:
        _print_text(report)
    return 0
