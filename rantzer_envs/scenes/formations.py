"""Named formation presets (docs/theory.md, "Formations") and :func:`formation_spec`: a name, a file or a spec to a
spec.

The generic presets share one scale: neighbour spacing ``L = 1``, robot radius ``r_a = 0.1`` and a repulsion
zone (centre distance) ``sqrt(d + 4 r_a^2) = 0.4 L`` that is also the sensing range, with ``c = d / 3`` and
``k_r = 0.0425 d^2`` (the recipe of ``paper-fig2``: bound (11) is about 1 for four robots). Every desired
formation keeps neighbours at least ``0.6 L`` apart, so repulsion is inactive at ``Phi`` (Lemma 6).

The arena (region of random starts) is the bounding box of the desired formation grown by ``L`` on every
side for the rings (``square``, ``triangle``, ``hexagon``), by ``L / 2`` for ``grid`` and ``random`` (about
one robot per ``L^2``) and by ``L / 2`` along ``line`` (one robot per ``L`` of length, height ``2 L``): the
scalable presets keep their density as ``num_robots`` grows.

``trap-square`` and ``trap-random7`` are dense (nearest pair ``1.05 sqrt(d + 4 r_a^2)`` apart, repulsion still
inactive at ``Phi``): the formation auditor's counterexamples to Theorem 7 (docs/theory.md, "Formations"); their
arena is the bounding box grown by ``L``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial import Delaunay

from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes.io import load_formation
from rantzer_envs.scenes.model import FormationSpec
from rantzer_envs.scenes.presets import paper_fig2, paper_fig2_wide
from rantzer_envs.validation import is_int

#: Neighbour spacing of the generic presets (length units).
SPACING = 1.0
#: Robot radius of the generic presets (length units).
ROBOT_RADIUS = 0.1
#: Repulsion zone and sensing range of the generic presets, a centre distance (length units).
ZONE_RADIUS = 0.4
#: Largest ``num_robots`` a scalable preset accepts.
MAX_ROBOTS = 10_000

_D = ZONE_RADIUS**2 - 4 * ROBOT_RADIUS**2
GENERIC_REPULSION = RepulsiveProfile(k_r=0.0425 * _D**2, c=_D / 3, d=_D)

#: Default ``num_robots`` of the presets that scale with it.
DEFAULT_SIZES = {"line": 5, "grid": 16, "random": 10}


def _from_positions(
    name: str, positions: np.ndarray, edges: list[tuple[int, int]], margin: tuple[float, float]
) -> FormationSpec:
    """A generic-scale spec whose offsets are ``c_ij = p_i - p_j`` of ``positions`` ``(N, 2)``.

    The arena is the bounding box of the centred positions grown by ``margin`` ``(x, y)``.
    """
    pos = np.asarray(positions, dtype=np.float64)
    offsets = tuple((float(pos[i, 0] - pos[j, 0]), float(pos[i, 1] - pos[j, 1])) for i, j in edges)
    centred = pos - pos.mean(axis=0)
    lo = centred.min(axis=0) - np.asarray(margin)
    hi = centred.max(axis=0) + np.asarray(margin)
    return FormationSpec(
        num_robots=len(pos),
        robot_radius=ROBOT_RADIUS,
        edges=tuple(edges),
        offsets=offsets,
        sensing_range=ZONE_RADIUS,
        repulsion=GENERIC_REPULSION,
        arena=((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))),
        name=name,
    )


def from_positions(
    name: str, positions: np.ndarray, edges: list[tuple[int, int]], margin: tuple[float, float] | None = None
) -> FormationSpec:
    """A generic-scale spec (``r_a``, repulsion and sensing range of the presets) with ``c_ij = p_i - p_j`` of
    ``positions`` ``(N, 2)``; the arena is their bounding box grown by ``margin`` (default ``(L, L)``)."""
    return _from_positions(name, positions, edges, (SPACING, SPACING) if margin is None else margin)


def _ring(name: str, n: int) -> FormationSpec:
    """``n`` robots on a regular polygon of side ``L``, the cycle graph."""
    radius = SPACING / (2 * np.sin(np.pi / n))
    angles = 2 * np.pi * np.arange(n) / n + np.pi / 2
    pos = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return _from_positions(name, pos, [(k, (k + 1) % n) for k in range(n)], (SPACING, SPACING))


def square() -> FormationSpec:
    """Four robots on a square of side ``L``, graph the 4-cycle."""
    return _ring("square", 4)


def triangle() -> FormationSpec:
    """Three robots on an equilateral triangle of side ``L``, graph the 3-cycle."""
    return _ring("triangle", 3)


def hexagon() -> FormationSpec:
    """Six robots on a regular hexagon of side ``L``, graph the 6-cycle."""
    return _ring("hexagon", 6)


def line(num_robots: int) -> FormationSpec:
    """``num_robots`` robots on a horizontal line with spacing ``L``, graph the path."""
    pos = np.stack([SPACING * np.arange(num_robots), np.zeros(num_robots)], axis=1)
    return _from_positions("line", pos, [(k, k + 1) for k in range(num_robots - 1)], (SPACING / 2, SPACING))


def grid(num_robots: int) -> FormationSpec:
    """A square lattice of spacing ``L`` filled row by row (``ceil(sqrt N)`` columns), 4-neighbour graph."""
    cols = int(np.ceil(np.sqrt(num_robots)))
    k = np.arange(num_robots)
    pos = SPACING * np.stack([k % cols, k // cols], axis=1).astype(np.float64)
    edges = [(i, i + 1) for i in range(num_robots - 1) if (i + 1) % cols != 0]
    edges += [(i, i + cols) for i in range(num_robots - cols)]
    return _from_positions("grid", pos, edges, (SPACING / 2, SPACING / 2))


def random_formation(num_robots: int, seed: int | None) -> FormationSpec:
    """A seeded random shape and connected graph for any ``N``.

    Shape: ``N`` distinct random sites of a lattice of spacing ``L`` with ``ceil(sqrt N)`` columns and
    ``ceil(N / columns)`` rows, each jittered
    uniformly by at most ``0.2 L`` per axis (neighbours stay at least ``0.6 L`` apart). Graph: the Delaunay
    edges no longer than ``1.5 L`` together with a Euclidean minimum spanning tree of the Delaunay graph
    (connected for any ``N``).
    """
    rng = np.random.default_rng(seed)
    cols = int(np.ceil(np.sqrt(num_robots)))
    rows = int(np.ceil(num_robots / cols))
    sites = np.sort(rng.choice(cols * rows, size=num_robots, replace=False))
    pos = SPACING * np.stack([sites % cols, sites // cols], axis=1).astype(np.float64)
    pos += rng.uniform(-0.2 * SPACING, 0.2 * SPACING, size=pos.shape)
    if num_robots == 2:
        return _from_positions("random", pos, [(0, 1)], (SPACING / 2, SPACING / 2))
    if num_robots == 3 or np.linalg.matrix_rank(pos[1:] - pos[0]) < 2:
        tri_edges = {(i, j) for i in range(num_robots) for j in range(i + 1, num_robots)}
    else:
        tri = Delaunay(pos)
        simplex_edges = np.concatenate([tri.simplices[:, [a, b]] for a, b in ((0, 1), (1, 2), (0, 2))])
        tri_edges = {(int(min(i, j)), int(max(i, j))) for i, j in simplex_edges}
    pairs = np.array(sorted(tri_edges), dtype=np.int64)
    length = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    weights = coo_matrix((length, (pairs[:, 0], pairs[:, 1])), shape=(num_robots, num_robots))
    tree = minimum_spanning_tree(weights).tocoo()
    keep = {(int(min(i, j)), int(max(i, j))) for i, j in zip(tree.row, tree.col)}
    keep |= {(int(i), int(j)) for (i, j), ell in zip(pairs, length) if ell <= 1.5 * SPACING}
    return _from_positions("random", pos, sorted(keep), (SPACING / 2, SPACING / 2))


#: Desired positions of ``trap-random7``: the ``random`` preset's shape for N = 7, seed 5, scaled so its nearest
#: pair is 1.05 repulsion zones apart (docs/theory.md, "Formations": a counterexample to Theorem 7 up to about
#: 12 x bound (11)).
_TRAP_RANDOM7 = (
    (-0.5311, -0.603),
    (0.6762, -0.4806),
    (-0.4927, -0.0178),
    (0.1642, 0.076),
    (0.6448, -0.0264),
    (-0.4403, 0.5382),
    (-0.021, 0.5136),
)
_TRAP_RANDOM7_EDGES = [(0, 2), (1, 3), (1, 4), (2, 3), (2, 5), (2, 6), (3, 4), (3, 6), (5, 6)]


def trap_square() -> FormationSpec:
    """The square of side ``1.05 sqrt(d + 4 r_a^2)`` (= 0.42 L), the 4-cycle: repulsion inactive at ``Phi``, yet
    controller (8) at 1.1 x bound (11) has a certified spurious minimum (two opposite robots swapped, held apart
    by their repulsion); docs/theory.md, "Formations"."""
    half = 0.5 * 1.05 * ZONE_RADIUS * np.sqrt(2.0)
    pos = np.array([[0.0, half], [-half, 0.0], [0.0, -half], [half, 0.0]])
    spec = _from_positions("trap-square", pos, [(0, 1), (1, 2), (2, 3), (3, 0)], (SPACING, SPACING))
    return spec


def trap_random7() -> FormationSpec:
    """Seven robots, nine edges, nearest pair 1.05 repulsion zones apart: a certified spurious minimum of
    controller (8) from 1.1 x to about 12 x bound (11); docs/theory.md, "Formations"."""
    return _from_positions("trap-random7", np.array(_TRAP_RANDOM7), _TRAP_RANDOM7_EDGES, (SPACING, SPACING))


_FIXED: dict[str, Callable[[], FormationSpec]] = {
    "paper-fig2": paper_fig2,
    "paper-fig2-wide": paper_fig2_wide,
    "square": square,
    "triangle": triangle,
    "hexagon": hexagon,
    "trap-square": trap_square,
    "trap-random7": trap_random7,
}
_SCALABLE: dict[str, Callable[[int, int | None], FormationSpec]] = {
    "line": lambda n, seed: line(n),
    "grid": lambda n, seed: grid(n),
    "random": random_formation,
}

#: Every preset name, in documentation order.
FORMATION_PRESETS: tuple[str, ...] = (*_FIXED, *_SCALABLE)


def formation_preset(name: str, num_robots: int | None = None, seed: int | None = None) -> FormationSpec:
    """The preset ``name`` (one of :data:`FORMATION_PRESETS`).

    Parameters
    ----------
    name : str
    num_robots : int, optional
        ``N`` for ``line``, ``grid`` and ``random`` (default :data:`DEFAULT_SIZES`); for the fixed-size
        presets it must be None or equal to their ``N``.
    seed : int, optional
        Seed of the ``random`` preset's shape and graph (ignored by the deterministic presets).
    """
    if name in _FIXED:
        spec = _FIXED[name]()
        if num_robots is not None and num_robots != spec.num_robots:
            raise ValueError(
                f"num_robots={num_robots!r}: the {name!r} preset has exactly {spec.num_robots} robots; "
                f"only {', '.join(_SCALABLE)} take num_robots"
            )
        return spec
    if name in _SCALABLE:
        n = DEFAULT_SIZES[name] if num_robots is None else num_robots
        if not is_int(n) or not 2 <= n <= MAX_ROBOTS:
            raise ValueError(f"num_robots={n!r}: must be an integer in [2, {MAX_ROBOTS}]")
        if seed is not None and (not is_int(seed) or seed < 0):
            raise ValueError(f"seed={seed!r}: must be None or an integer >= 0")
        return _SCALABLE[name](int(n), seed)
    raise ValueError(f"formation={name!r}: not a preset; presets are {', '.join(FORMATION_PRESETS)}")


def formation_spec(
    spec: str | Path | FormationSpec, num_robots: int | None = None, seed: int | None = None
) -> FormationSpec:
    """A :class:`FormationSpec` from a preset name, a formation file (``.yaml``/``.yml``/``.json``) or a spec.

    ``num_robots`` and ``seed`` apply to preset names only; with a file or a spec ``num_robots`` must be None
    or match.
    """
    if isinstance(spec, str) and spec in FORMATION_PRESETS:
        return formation_preset(spec, num_robots, seed)
    if isinstance(spec, FormationSpec):
        out = spec
    elif isinstance(spec, (str, Path)):
        path = Path(spec)
        if path.suffix.lower() not in {".yaml", ".yml", ".json"} and not path.exists():
            raise ValueError(
                f"formation={str(spec)!r}: not a preset ({', '.join(FORMATION_PRESETS)}) "
                "nor a formation file (.yaml/.yml/.json)"
            )
        out = load_formation(path)
    else:
        raise ValueError(f"formation={spec!r}: must be a preset name, a file path or a FormationSpec")
    if num_robots is not None and num_robots != out.num_robots:
        raise ValueError(
            f"num_robots={num_robots!r}: the formation {out.name!r} has {out.num_robots} robots; "
            "num_robots only resizes the line, grid and random presets"
        )
    return out
