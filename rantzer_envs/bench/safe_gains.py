"""The auditor's gains of the suites' scenes: ``M m1`` of a navigation scene, bound (11) of a formation, and the
safe gain (``analytic:safe``, ``--sweep-gain``) of every episode, computed once per distinct scene or shape in the
parent (over ``--workers``); navigation's are cached in ``OUT/safe_gains.json`` by a fingerprint of the scene's
geometry."""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.bench.episodes import Episode, Scene, parallel_map
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_formation, gain_bound_single
from rantzer_envs.core.profile import FloatArray, RepulsiveProfile
from rantzer_envs.scenes.io import nav_scene_to_dict
from rantzer_envs.scenes.model import FormationSpec, NavScene, Obstacle

CACHE_VERSION = 1
#: ``formation-trap``'s presets (their auditor's search uses every structured start).
TRAP_PRESETS = ("trap-square", "trap-random7")
#: Formation ``analytic:safe``: the auditor's safe gain times ``1 + SAFE_MARGIN`` (never below the paper gain).
SAFE_MARGIN = 0.1
#: Structured starts seeding the auditor's search for a formation shape (the trap presets use all of them).
SAFE_SEEDS = 24


def scene_key(scene: NavScene) -> str:
    """A fingerprint of a scene's goal, obstacles, robot radius, repulsion and arena (not start or name)."""
    data = nav_scene_to_dict(scene.with_start(None))
    data.pop("name", None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


def _compute(scene: NavScene) -> float:
    from rantzer_envs.audit import safe_gain

    return float(safe_gain(scene))


@functools.lru_cache(maxsize=256)
def _bound(repulsion: RepulsiveProfile, obstacles: tuple[Obstacle, ...], robot_radius: float) -> float:
    return gain_bound_single(repulsion, [o.radius for o in obstacles], robot_radius)


def paper_bound(scene: NavScene) -> float:
    """Bound (6) ``M m1`` of a scene, memoised per process by its obstacles (seconds for the forest)."""
    return _bound(scene.repulsion, scene.obstacles, scene.robot_radius)


def _load(path: Path) -> dict[str, float]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    gains = data.get("gains") if isinstance(data, dict) and data.get("version") == CACHE_VERSION else None
    gains = gains if isinstance(gains, dict) else {}
    return {str(k): float(v) for k, v in gains.items() if isinstance(v, (int, float))}


def paper_gain(spec: FormationSpec, factor: float = PAPER_GAIN_FACTOR) -> float:
    """``factor x`` bound (11) of ``spec``."""
    return factor * gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)


def _shape_key(spec: FormationSpec) -> FormationSpec:
    return replace(spec, start=None, arena=None, name="custom")


@functools.lru_cache(maxsize=64)
def certified_minima(shape: FormationSpec, seeds_limit: int | None = None) -> tuple[tuple[FloatArray, ...], float]:
    """The formation auditor at the paper gain: ``(certified spurious minima, safe gain)``. Newton is seeded at the
    structured starts (:func:`~rantzer_envs.audit.formation_search.structured_starts`, at most ``seeds_limit``) and
    the stalled ends of controller (8)'s flow from them; the safe gain is the auditor's bisection on certified minima
    (:func:`~rantzer_envs.audit.formation_search.safe_formation_gain`), 0 when none is found at the paper gain."""
    from rantzer_envs.audit.formation_critical import solve_critical_points
    from rantzer_envs.audit.formation_search import flow_ends, safe_formation_gain, structured_starts

    k_p = paper_gain(shape)
    starts, _ = structured_starts(shape, 0, limit=seeds_limit)
    seeds = np.concatenate([starts, flow_ends(shape, k_p, starts)])
    points = solve_critical_points(shape, k_p, seeds)
    minima = tuple(p.q for p in points if p.spurious_minimum)
    if not minima:
        return (), 0.0
    bound = gain_bound_formation(shape.repulsion, shape.robot_radius, shape.degrees)
    return minima, float(safe_formation_gain(shape, bound, seeds, known={k_p: tuple(points)}).gain)


def auditor_safe_gain(spec: FormationSpec) -> float:
    """The auditor's safe ``k_f`` of an episode's shape (0: no spurious minimum found at the paper gain), with
    :data:`SAFE_SEEDS` structured starts (all of them for the trap presets); memoised per distinct shape."""
    limit = None if spec.name in TRAP_PRESETS else SAFE_SEEDS
    return certified_minima(_shape_key(spec), limit)[1]


def formation_k_f(spec: FormationSpec, gain: str | float, factor: float | None, safe: float | None) -> float:
    """``k_f`` of an analytic spec: a number; ``"paper"`` = ``factor`` (1.1) x bound (11); ``"safe"`` = the paper gain
    when the auditor finds no spurious minimum at it (``safe == 0``), else ``(1 + SAFE_MARGIN) x`` its safe gain."""
    k_p = paper_gain(spec, PAPER_GAIN_FACTOR if factor is None else factor)
    if gain == "paper":
        return k_p
    if gain == "safe":
        safe = auditor_safe_gain(spec) if safe is None else safe
        return k_p if safe <= 0 else max(k_p, (1.0 + SAFE_MARGIN) * safe)
    return float(gain)


def stiffness(spec: FormationSpec, k_f: float) -> float:
    """``max(1, k_f / k_p)``: how much stiffer the analytic policy at ``k_f`` is than at the paper gain ``k_p``."""
    return max(1.0, k_f / paper_gain(spec))


def _key(scene: Scene) -> Any:
    return scene_key(scene) if isinstance(scene, NavScene) else _shape_key(scene)


def _safe_gain(scene: Scene) -> float:
    return _compute(scene) if isinstance(scene, NavScene) else auditor_safe_gain(scene)


def attach_safe_gains(
    suites: dict[str, tuple[Episode, ...]], cache: Path | None = None, *, workers: int = 1
) -> dict[str, tuple[Episode, ...]]:
    """The suites with ``Episode.safe_gain`` set for every episode: navigation scenes (``cache``: the JSON file of
    known gains, read and updated) and formation shapes, computed once per distinct scene or shape."""
    known: dict[Any, float] = _load(cache) if cache is not None else {}
    start = dict(known)
    todo: dict[Any, Scene] = {}
    for episodes in suites.values():
        for e in episodes:
            key = _key(e.scene)
            if e.safe_gain is not None:  # computed by the suite itself (``trap`` certifies it)
                if isinstance(e.scene, NavScene):
                    known.setdefault(key, e.safe_gain)
            elif key not in known:
                todo.setdefault(key, e.scene.with_start(None) if isinstance(e.scene, NavScene) else e.scene)
    known.update(zip(todo, parallel_map(_safe_gain, list(todo.values()), workers)))
    if cache is not None and known != start:
        text = json.dumps({"version": CACHE_VERSION, "gains": known}, indent=1)
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_text(text + "\n", encoding="utf-8")

    def attach(e: Episode) -> Episode:
        return e if e.safe_gain is not None else replace(e, safe_gain=known[_key(e.scene)])

    return {name: tuple(map(attach, episodes)) for name, episodes in suites.items()}
