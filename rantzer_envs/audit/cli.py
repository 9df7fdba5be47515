"""``rantzer audit SCENE [--gain K] [--basins N] [--seed S] [--offset L] [--json] [--plot FILE]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rantzer_envs.audit.formation import FormationReport, audit_formation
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


def _gain(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--gain={text!r}: must be a number > 0") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"--gain={text!r}: must be a finite number > 0")
    return value


def _offset(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--offset={text!r}: must be a number > 0") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"--offset={text!r}: must be a finite number > 0")
    return value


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
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--plot", type=Path, default=None, metavar="FILE", help="write a PNG figure")
    return parser


def _print_formation_points(points: list[dict[str, Any]]) -> None:
    print(f"critical_points: {len(points)} (modulo translation)")
    for c in points:
        tag = (
            " (spurious minimum, certified)" if c["spurious_minimum"] else (" (formation)" if c["at_formation"] else "")
        )
        eig = ", ".join(f"{v:.4g}" for v in c["eigenvalues"][:6]) + (", ..." if len(c["eigenvalues"]) > 6 else "")
        print(f"  {c['kind']:<10} phi={c['phi']:.6g} edge_error={c['formation_error']:.4g} eig=({eig}){tag}")
        if c["spurious_minimum"]:
            print("    q=" + " ".join(f"({x:+.4f},{y:+.4f})" for x, y in c["q"]))


def _print_text(report: AuditReport | FormationReport) -> None:
    data = report.to_dict()
    for key, value in data.items():
        if key == "critical_points" and isinstance(report, FormationReport):
            _print_formation_points(value)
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
    if getattr(args, "offset", None) is not None:
        if isinstance(scene, FormationSpec):
            raise ValueError(f"--offset={args.offset}: applies to a navigation scene, not to a formation")
        scene = offset_scene(scene, args.offset)
    report: AuditReport | FormationReport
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
