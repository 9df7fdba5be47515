"""Scene and formation files: YAML or JSON, ``yaml.safe_load`` only, unknown keys are errors."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import yaml

from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes.model import FormationSpec, NavScene, Obstacle, as_point

T = TypeVar("T")

NAV_KEYS = {"goal", "start", "robot_radius", "arena", "repulsion", "obstacles", "name"}
NAV_REQUIRED = {"goal", "repulsion"}
FORMATION_KEYS = {
    "num_robots",
    "robot_radius",
    "edges",
    "offsets",
    "desired",
    "sensing_range",
    "repulsion",
    "start",
    "arena",
    "allow_active_repulsion",
    "name",
}
FORMATION_REQUIRED = {"robot_radius", "edges", "sensing_range", "repulsion"}


def _check_keys(data: object, allowed: set[str], required: set[str], where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed keys are {sorted(allowed)}")
    missing = sorted(required - set(data))
    if missing:
        raise ValueError(f"{where}: missing required key(s) {missing}")
    return data


def repulsion_from_dict(data: object, where: str = "repulsion") -> RepulsiveProfile:
    """``{k_r, c, d}`` to a validated :class:`RepulsiveProfile`."""
    d = _check_keys(data, {"k_r", "c", "d"}, {"k_r", "c", "d"}, where)
    return RepulsiveProfile(k_r=d["k_r"], c=d["c"], d=d["d"])


def repulsion_to_dict(profile: RepulsiveProfile) -> dict[str, float]:
    return {"k_r": profile.k_r, "c": profile.c, "d": profile.d}


def nav_scene_from_dict(data: object) -> NavScene:
    """A :class:`NavScene` from the public scene-file mapping (see ``docs/scene-format.md``)."""
    d = _check_keys(data, NAV_KEYS, NAV_REQUIRED, "scene")
    obstacles_raw = d.get("obstacles")
    if obstacles_raw is None:
        obstacles_raw = []
    if not isinstance(obstacles_raw, list):
        raise ValueError(f"obstacles={obstacles_raw!r}: must be a list of {{center, radius}}")
    obstacles = []
    for k, o in enumerate(obstacles_raw):
        od = _check_keys(o, {"center", "radius"}, {"center", "radius"}, f"obstacles[{k}]")
        try:
            obstacles.append(Obstacle(center=od["center"], radius=od["radius"]))
        except ValueError as exc:
            raise ValueError(f"obstacles[{k}]: {exc}") from None
    return NavScene(
        goal=d["goal"],
        repulsion=repulsion_from_dict(d["repulsion"]),
        obstacles=tuple(obstacles),
        start=d.get("start"),
        robot_radius=d.get("robot_radius", 0.0),
        arena=d.get("arena"),
        name=d.get("name", "custom"),
    )


def nav_scene_to_dict(scene: NavScene) -> dict[str, Any]:
    """The inverse of :func:`nav_scene_from_dict`."""
    out: dict[str, Any] = {"name": scene.name, "goal": list(scene.goal)}
    if scene.start is not None:
        out["start"] = list(scene.start)
    out["robot_radius"] = scene.robot_radius
    if scene.arena is not None:
        out["arena"] = [list(scene.arena[0]), list(scene.arena[1])]
    out["repulsion"] = repulsion_to_dict(scene.repulsion)
    out["obstacles"] = [{"center": list(o.center), "radius": o.radius} for o in scene.obstacles]
    return out


def formation_from_dict(data: object) -> FormationSpec:
    """A :class:`FormationSpec` from a mapping: ``offsets`` per edge, or ``desired`` positions."""
    d = _check_keys(data, FORMATION_KEYS, FORMATION_REQUIRED, "formation")
    if ("offsets" in d) == ("desired" in d):
        raise ValueError("formation: give exactly one of 'offsets' (c_ij per edge) or 'desired' (positions)")
    edges = d["edges"]
    if not isinstance(edges, list):
        raise ValueError(f"edges={edges!r}: must be a list of [i, j] pairs")
    if "desired" in d:
        desired = d["desired"]
        if not isinstance(desired, list):
            raise ValueError(f"desired={desired!r}: must be a list of [x, y] positions")
        pts = [as_point(p, f"desired[{k}]") for k, p in enumerate(desired)]
        num = d.get("num_robots", len(pts))
        if num != len(pts):
            raise ValueError(f"desired: {len(pts)} positions given for num_robots={num}")
        offsets = []
        for k, e in enumerate(edges):
            if not isinstance(e, list) or len(e) != 2 or not all(isinstance(v, int) and 0 <= v < len(pts) for v in e):
                raise ValueError(f"edges[{k}]={e!r}: must be a pair of robot indices in [0, {len(pts)})")
            offsets.append((pts[e[0]][0] - pts[e[1]][0], pts[e[0]][1] - pts[e[1]][1]))
    else:
        offsets = d["offsets"]
        if not isinstance(offsets, list):
            raise ValueError(f"offsets={offsets!r}: must be a list of [x, y] per edge")
        if "num_robots" not in d:
            raise ValueError("formation: 'num_robots' is required with 'offsets'")
        num = d["num_robots"]
    start = d.get("start")
    if start is not None and not isinstance(start, list):
        raise ValueError(f"start={start!r}: must be a list of [x, y] positions")
    return FormationSpec(
        num_robots=num,
        robot_radius=d["robot_radius"],
        edges=tuple(tuple(e) if isinstance(e, list) else e for e in edges),
        offsets=tuple(offsets),
        sensing_range=d["sensing_range"],
        repulsion=repulsion_from_dict(d["repulsion"]),
        start=tuple(start) if start is not None else None,
        arena=d.get("arena"),
        allow_active_repulsion=d.get("allow_active_repulsion", False),
        name=d.get("name", "custom"),
    )


def formation_to_dict(spec: FormationSpec) -> dict[str, Any]:
    """The inverse of :func:`formation_from_dict` (written with ``offsets``)."""
    out: dict[str, Any] = {
        "name": spec.name,
        "num_robots": spec.num_robots,
        "robot_radius": spec.robot_radius,
        "edges": [list(e) for e in spec.edges],
        "offsets": [list(c) for c in spec.offsets],
        "sensing_range": spec.sensing_range,
        "repulsion": repulsion_to_dict(spec.repulsion),
    }
    if spec.start is not None:
        out["start"] = [list(p) for p in spec.start]
    if spec.arena is not None:
        out["arena"] = [list(spec.arena[0]), list(spec.arena[1])]
    if spec.allow_active_repulsion:
        out["allow_active_repulsion"] = True
    return out


def _read(path: str | Path) -> object:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"scene file {str(p)!r}: cannot be read ({exc.strerror or exc})") from None
    try:
        if p.suffix.lower() == ".json":
            return json.loads(text)
        return yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"scene file {str(p)!r}: not valid YAML/JSON ({first})") from None


def _load(path: str | Path, parse: Callable[[Any], T], what: str) -> T:
    """``parse`` of the file's data; its errors name the ``what`` file (those of reading it, the scene file)."""
    try:
        return parse(_read(path))
    except ValueError as exc:
        if str(exc).startswith("scene file"):
            raise
        raise ValueError(f"{what} file {str(path)!r}: {exc}") from None


def load_nav_scene(path: str | Path) -> NavScene:
    """Load a navigation scene file (``.yaml``, ``.yml`` or ``.json``)."""
    return _load(path, nav_scene_from_dict, "scene")


def load_formation(path: str | Path) -> FormationSpec:
    """Load a formation file (``.yaml``, ``.yml`` or ``.json``)."""
    return _load(path, formation_from_dict, "formation")


def dump(data: dict[str, Any], path: str | Path) -> None:
    """Write a scene or formation mapping as YAML (or JSON for a ``.json`` path)."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        p.write_text(json.dumps(data, indent=2), encoding="utf-8")
    else:
        p.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
