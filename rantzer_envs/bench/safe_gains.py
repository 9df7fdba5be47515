"""The auditor's safe gain of every suite scene (``analytic:safe``, ``--sweep-gain``), computed once per
distinct scene in the parent (over ``--workers``) and cached in ``OUT/safe_gains.json`` by a fingerprint of
the scene's geometry."""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import replace
from pathlib import Path

from rantzer_envs.bench.episodes import Episode, parallel_map
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes.io import nav_scene_to_dict
from rantzer_envs.scenes.model import NavScene, Obstacle

CACHE_VERSION = 1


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
    return (
        {str(k): float(v) for k, v in gains.items() if isinstance(v, (int, float))} if isinstance(gains, dict) else {}
    )


def _with_gain(episode: Episode, known: dict[str, float]) -> Episode:
    if not isinstance(episode.scene, NavScene) or episode.safe_gain is not None:
        return episode
    return replace(episode, safe_gain=known[scene_key(episode.scene)])


def attach_safe_gains(
    suites: dict[str, tuple[Episode, ...]], cache: Path | None, *, workers: int = 1
) -> dict[str, tuple[Episode, ...]]:
    """The suites with ``Episode.safe_gain`` set for every navigation episode (``cache``: the JSON file of
    known gains, read and updated; None: none)."""
    known = _load(cache) if cache is not None else {}
    start = dict(known)
    todo: dict[str, NavScene] = {}
    for episodes in suites.values():
        for e in episodes:
            if isinstance(e.scene, NavScene):
                key = scene_key(e.scene)
                if e.safe_gain is not None:  # computed by the suite itself (``trap`` certifies it)
                    known.setdefault(key, e.safe_gain)
                elif key not in known:
                    todo.setdefault(key, e.scene.with_start(None))
    known.update(zip(todo, parallel_map(_compute, list(todo.values()), workers)))
    if cache is not None and known != start:
        text = json.dumps({"version": CACHE_VERSION, "gains": known}, indent=1)
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_text(text + "\n", encoding="utf-8")
    return {name: tuple(_with_gain(e, known) for e in episodes) for name, episodes in suites.items()}
