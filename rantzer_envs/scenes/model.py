"""Frozen, validated scene types: a navigation scene and a formation spec (THEORY.md 1, 6)."""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from rantzer_envs.core.formation import NeighbourTable, neighbour_table
from rantzer_envs.core.profile import FloatArray, RepulsiveProfile

_D = TypeVar("_D")

Point = tuple[float, float]


def as_point(value: object, name: str) -> Point:
    """A finite 2-vector as a tuple, or ``ValueError`` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a pair of numbers [x, y]") from None
    if arr.shape != (2,) or isinstance(value, (str, bytes)):
        raise ValueError(f"{name}={value!r}: must be a pair of numbers [x, y]")
    if isinstance(value, (list, tuple)) and any(isinstance(v, (bool, np.bool_)) for v in value):
        raise ValueError(f"{name}={value!r}: must be a pair of numbers [x, y], not booleans")
    if isinstance(value, np.ndarray) and value.dtype.kind not in "iuf":
        raise ValueError(f"{name}={value!r}: must be a pair of numbers [x, y]")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r}: must be finite")
    return (float(arr[0]), float(arr[1]))


def coerce_dataclass(cls: type[_D], value: object, name: str) -> _D:
    """``value`` itself if it is a ``cls``, else ``cls(**value)`` from a mapping of some of its fields.

    Anything else, or a key that is not a field, raises ``ValueError`` naming ``name`` and the allowed keys.
    """
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"{name}={value!r}: must be a mapping or {cls.__name__}")
    allowed = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise ValueError(f"{name}: unknown key(s) {unknown}; allowed keys are {sorted(allowed)}")
    return cls(**value)


def as_real(value: object, name: str, *, minimum: float | None = None, strict: bool = False) -> float:
    """A finite real number, optionally ``>= minimum`` (``> minimum`` with ``strict``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}={value!r}: must be a real number")
    out = float(value)
    if not np.isfinite(out):
        raise ValueError(f"{name}={value!r}: must be finite")
    if minimum is not None and (out <= minimum if strict else out < minimum):
        raise ValueError(f"{name}={value!r}: must be {'>' if strict else '>='} {minimum}")
    return out


def as_arena(value: object, name: str = "arena") -> tuple[Point, Point] | None:
    """``((xmin, ymin), (xmax, ymax))`` with ``min < max``, or None."""
    if value is None:
        return None
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
        raise ValueError(f"{name}={value!r}: must be [[xmin, ymin], [xmax, ymax]]")
    lo = as_point(value[0], f"{name}[0]")
    hi = as_point(value[1], f"{name}[1]")
    if not (lo[0] < hi[0] and lo[1] < hi[1]):
        raise ValueError(f"{name}={value!r}: lower corner must be below and left of the upper corner")
    return (lo, hi)


def as_name(value: object, name: str = "name") -> str:
    """A label: a non-empty string."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name}={value!r}: must be a non-empty string")
    return value


def _inside_arena(p: Point, arena: tuple[Point, Point] | None) -> bool:
    return arena is None or (arena[0][0] <= p[0] <= arena[1][0] and arena[0][1] <= p[1] <= arena[1][1])


@dataclass(frozen=True)
class Obstacle:
    """A static circular obstacle: ``center`` (length units) and ``radius`` (> 0)."""

    center: Point
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", as_point(self.center, "obstacle.center"))
        object.__setattr__(self, "radius", as_real(self.radius, "obstacle.radius", minimum=0.0, strict=True))


#: Scenes with more obstacles than this find overlapping pairs with a k-d tree instead of all pairs.
PAIRWISE_MAX = 512


def _first_overlap(centers: FloatArray, radii: FloatArray) -> tuple[int, int, float] | None:
    """The first pair ``i < j`` (in lexicographic order) of touching or overlapping discs and its surface gap.

    All pairs for small scenes; for large ones only the pairs closer than twice the largest radius (k-d
    tree), so a scene of thousands of discs is checked in milliseconds.
    """
    m = radii.shape[0]
    if m < 2:
        return None
    if m <= PAIRWISE_MAX:
        i, j = np.triu_indices(m, 1)
    else:
        from scipy.spatial import cKDTree

        pairs = cKDTree(centers).query_pairs(2.0 * float(radii.max()), output_type="ndarray")
        if pairs.size == 0:
            return None
        i, j = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    gap = np.sqrt(np.sum((centers[i] - centers[j]) ** 2, axis=1)) - radii[i] - radii[j]
    bad = np.flatnonzero(gap <= 0)
    if bad.size == 0:
        return None
    first = bad[np.lexsort((j[bad], i[bad]))[0]]
    return int(i[first]), int(j[first]), float(gap[first])


@dataclass(frozen=True)
class NavScene:
    """A single-robot navigation scene (THEORY 1).

    Parameters
    ----------
    goal : (x, y)
        ``q*``; must lie outside every repulsion zone ``beta_o < d`` (the paper assumes no repulsion at q*).
    repulsion : RepulsiveProfile
        ``k_r, c, d`` of the repulsive profile.
    obstacles : tuple of Obstacle
        Pairwise disjoint discs.
    start : (x, y), optional
        Initial position (outside every inflated obstacle); None lets the env draw one.
    robot_radius : float
        Disc robot radius (0: point robot, as in the paper); obstacles are inflated by it.
    arena : ((xmin, ymin), (xmax, ymax)), optional
        Walls; goal and start must lie inside.
    name : str
        A label for reports.
    """

    goal: Point
    repulsion: RepulsiveProfile
    obstacles: tuple[Obstacle, ...] = ()
    start: Point | None = None
    robot_radius: float = 0.0
    arena: tuple[Point, Point] | None = None
    name: str = "custom"
    centers: FloatArray = field(init=False, repr=False, compare=False)
    radii: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        as_name(self.name)
        set_(self, "goal", as_point(self.goal, "goal"))
        if not isinstance(self.repulsion, RepulsiveProfile):
            raise ValueError(f"repulsion={self.repulsion!r}: must be a RepulsiveProfile")
        obstacles = tuple(self.obstacles)
        for k, obs in enumerate(obstacles):
            if not isinstance(obs, Obstacle):
                raise ValueError(f"obstacles[{k}]={obs!r}: must be an Obstacle")
        set_(self, "obstacles", obstacles)
        set_(self, "robot_radius", as_real(self.robot_radius, "robot_radius", minimum=0.0))
        set_(self, "arena", as_arena(self.arena))
        if self.start is not None:
            set_(self, "start", as_point(self.start, "start"))
        centers = np.array([o.center for o in obstacles], dtype=np.float64).reshape(-1, 2)
        radii = np.array([o.radius for o in obstacles], dtype=np.float64)
        centers.setflags(write=False)
        radii.setflags(write=False)
        set_(self, "centers", centers)
        set_(self, "radii", radii)
        self._validate_geometry()

    def _validate_geometry(self) -> None:
        overlap = _first_overlap(self.centers, self.radii)
        if overlap is not None:
            i, j, gap = overlap
            raise ValueError(
                f"obstacles[{i}] and obstacles[{j}]: overlap (surface gap {gap:.6g}); obstacles must be disjoint"
            )
        beta_goal = self.betas(self.goal)
        for k, b in enumerate(beta_goal):
            if b <= 0:
                raise ValueError(
                    f"goal={list(self.goal)}: inside obstacles[{k}] (beta={b:.6g} <= 0); "
                    "the goal must be clear of every obstacle and its repulsion zone"
                )
        for k, b in enumerate(beta_goal):
            if b < self.repulsion.d:
                raise ValueError(
                    f"goal={list(self.goal)}: inside the repulsion zone of obstacles[{k}] "
                    f"(beta={b:.6g} < d={self.repulsion.d}); the goal must be clear of all zones"
                )
        if self.start is not None:
            for k, b in enumerate(self.betas(self.start)):
                if b <= 0:
                    raise ValueError(f"start={list(self.start)}: inside obstacles[{k}] (beta={b:.6g} <= 0)")
        for label, p in (("goal", self.goal), ("start", self.start)):
            if p is not None and not _inside_arena(p, self.arena):
                raise ValueError(f"{label}={list(p)}: outside arena={self.arena}")

    @property
    def inflated_radii(self) -> FloatArray:
        """Obstacle radii plus the robot radius, shape ``(M,)``."""
        return self.radii + self.robot_radius

    def betas(self, q: object) -> FloatArray:
        """``beta_o(q)`` with inflated radii, shape ``(..., M)``."""
        qa = np.asarray(q, dtype=np.float64)
        diff = qa[..., None, :] - self.centers
        return np.einsum("...i,...i->...", diff, diff) - self.inflated_radii**2

    def zone_radii(self) -> FloatArray:
        """Centre distances at which each obstacle's repulsion switches off, shape ``(M,)``."""
        return self.repulsion.zone_radius(self.inflated_radii)

    def with_start(self, start: Point | None) -> NavScene:
        """A copy with another start."""
        return NavScene(
            goal=self.goal,
            repulsion=self.repulsion,
            obstacles=self.obstacles,
            start=start,
            robot_radius=self.robot_radius,
            arena=self.arena,
            name=self.name,
        )


def _fundamental_cycle(parent: list[int], i: int, j: int) -> list[int]:
    """The tree path ``i -> j`` closed by the edge ``(i, j)``."""

    def ancestry(v: int) -> list[int]:
        chain = [v]
        while parent[v] != -1:
            v = parent[v]
            chain.append(v)
        return chain

    ai, aj = ancestry(i), ancestry(j)
    common = next(v for v in ai if v in set(aj))
    up = ai[: ai.index(common) + 1]
    down = aj[: aj.index(common)][::-1]
    return up + down + [i]


@dataclass(frozen=True)
class FormationSpec:
    """A formation task (THEORY 1, 6): N disc robots, a connected graph with offsets ``c_ij``.

    Parameters
    ----------
    num_robots : int
        ``N >= 2``.
    robot_radius : float
        ``r_a > 0``.
    edges : tuple of (i, j)
        Undirected formation graph, each edge once; must be connected.
    offsets : tuple of (x, y)
        ``c_ij`` (the desired ``q_i - q_j``) per edge; cycle sums must vanish.
    sensing_range : float
        Centre distance within which a robot senses another (``M_i``); must cover the repulsion zone
        ``sqrt(d + 4 r_a^2)``.
    repulsion : RepulsiveProfile
    start : tuple of (x, y), optional
        Initial positions (non-overlapping); None lets the env draw them.
    arena : ((xmin, ymin), (xmax, ymax)), optional
        Region for random starts.
    allow_active_repulsion : bool
        Opt out of Lemma 6's assumption that repulsion is inactive at the desired formation.
    name : str
    """

    num_robots: int
    robot_radius: float
    edges: tuple[tuple[int, int], ...]
    offsets: tuple[Point, ...]
    sensing_range: float
    repulsion: RepulsiveProfile
    start: tuple[Point, ...] | None = None
    arena: tuple[Point, Point] | None = None
    allow_active_repulsion: bool = False
    name: str = "custom"
    desired: FloatArray = field(init=False, repr=False, compare=False)
    table: NeighbourTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        as_name(self.name)
        n = self.num_robots
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise ValueError(f"num_robots={n!r}: must be an integer >= 2")
        set_(self, "num_robots", int(n))
        set_(self, "robot_radius", as_real(self.robot_radius, "robot_radius", minimum=0.0, strict=True))
        set_(self, "sensing_range", as_real(self.sensing_range, "sensing_range", minimum=0.0, strict=True))
        if not isinstance(self.repulsion, RepulsiveProfile):
            raise ValueError(f"repulsion={self.repulsion!r}: must be a RepulsiveProfile")
        if not isinstance(self.allow_active_repulsion, bool):
            raise ValueError(f"allow_active_repulsion={self.allow_active_repulsion!r}: must be true or false")
        set_(self, "arena", as_arena(self.arena))
        self._set_graph()
        desired = self._solve_desired()
        desired.setflags(write=False)
        set_(self, "desired", desired)
        set_(self, "table", neighbour_table(n, self.edges, self.offsets))
        self._validate_shape()
        if self.start is not None:
            self._set_start()

    def _set_graph(self) -> None:
        n = self.num_robots
        edges: list[tuple[int, int]] = []
        seen: set[frozenset[int]] = set()
        for k, e in enumerate(self.edges):
            if not isinstance(e, (list, tuple, np.ndarray)) or len(e) != 2:
                raise ValueError(f"edges[{k}]={e!r}: must be a pair [i, j]")
            i, j = e
            for v in (i, j):
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < n:
                    raise ValueError(f"edges[{k}]={list(e)}: robot index {v!r} must be an integer in [0, {n})")
            if i == j:
                raise ValueError(f"edges[{k}]={list(e)}: a robot cannot be its own neighbour")
            key = frozenset((int(i), int(j)))
            if key in seen:
                raise ValueError(f"edges[{k}]={list(e)}: duplicate edge")
            seen.add(key)
            edges.append((int(i), int(j)))
        if len(self.offsets) != len(edges):
            raise ValueError(f"offsets: {len(self.offsets)} given for {len(edges)} edges; need one c_ij per edge")
        offsets = tuple(as_point(c, f"offsets[{k}]") for k, c in enumerate(self.offsets))
        object.__setattr__(self, "edges", tuple(edges))
        object.__setattr__(self, "offsets", offsets)

    def _solve_desired(self) -> FloatArray:
        """Positions ``c_i`` with ``c_i - c_j = c_ij`` (robot 0 at the origin), checking cycles."""
        n = self.num_robots
        adj: list[list[tuple[int, np.ndarray]]] = [[] for _ in range(n)]
        for (i, j), c in zip(self.edges, self.offsets):
            adj[i].append((j, -np.asarray(c)))  # c_j = c_i - c_ij
            adj[j].append((i, np.asarray(c)))
        pos = np.full((n, 2), np.nan)
        parent = [-1] * n
        pos[0] = 0.0
        queue = deque([0])
        while queue:
            v = queue.popleft()
            for w, delta in adj[v]:
                if np.isnan(pos[w, 0]):
                    pos[w] = pos[v] + delta
                    parent[w] = v
                    queue.append(w)
        missing = [v for v in range(n) if np.isnan(pos[v, 0])]
        if missing:
            raise ValueError(f"edges: the formation graph is disconnected (robots {missing} unreachable from 0)")
        scale = max(1.0, float(np.max(np.abs(self.offsets))))
        for (i, j), c in zip(self.edges, self.offsets):
            residual = pos[i] - pos[j] - np.asarray(c)
            if np.linalg.norm(residual) > 1e-9 * scale:
                cycle = _fundamental_cycle(parent, i, j)
                raise ValueError(
                    f"offsets: c_ij around the cycle {' -> '.join(map(str, cycle))} sum to "
                    f"{residual.round(12).tolist()}, not 0; the offsets are inconsistent"
                )
        return pos - pos.mean(axis=0)

    def _validate_shape(self) -> None:
        diff = self.desired[:, None, :] - self.desired[None, :, :]
        dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        n = self.num_robots
        iu = np.triu_indices(n, 1)
        for i, j in zip(*iu):
            if dist[i, j] <= 2 * self.robot_radius:
                raise ValueError(
                    f"offsets: the desired formation puts robots {i} and {j} at distance "
                    f"{dist[i, j]:.6g} <= 2 * robot_radius; it must be collision free"
                )
        zone = float(self.repulsion.zone_radius(2 * self.robot_radius))
        if not self.allow_active_repulsion:
            for i, j in zip(*iu):
                if dist[i, j] < zone:
                    raise ValueError(
                        f"offsets: robots {i} and {j} are {dist[i, j]:.6g} apart in the desired formation, "
                        f"inside the repulsion zone sqrt(d + 4 r_a^2)={zone:.6g}; Lemma 6 needs repulsion "
                        "inactive at the formation (set allow_active_repulsion: true to opt out)"
                    )
        if self.sensing_range < zone * (1 - 1e-12):
            raise ValueError(
                f"sensing_range={self.sensing_range!r}: must be >= sqrt(d + 4 r_a^2)={zone:.6g}, "
                "or robots would not sense every active repulsion (THEORY 2)"
            )

    def _set_start(self) -> None:
        start = self.start
        assert start is not None
        if len(start) != self.num_robots:
            raise ValueError(f"start: {len(start)} positions given for num_robots={self.num_robots}")
        pts = tuple(as_point(p, f"start[{k}]") for k, p in enumerate(start))
        arr = np.array(pts)
        for i in range(len(pts)):
            for j in range(i + 1, len(pts)):
                if np.linalg.norm(arr[i] - arr[j]) <= 2 * self.robot_radius:
                    raise ValueError(f"start: robots {i} and {j} overlap; start positions must be collision free")
        object.__setattr__(self, "start", pts)

    @property
    def edge_array(self) -> np.ndarray:
        """Edges as an int array, shape ``(E, 2)``."""
        return np.array(self.edges, dtype=np.int64).reshape(-1, 2)

    @property
    def offset_array(self) -> FloatArray:
        """Offsets ``c_ij`` as an array, shape ``(E, 2)``."""
        return np.array(self.offsets, dtype=np.float64).reshape(-1, 2)

    @property
    def degrees(self) -> np.ndarray:
        """``|N_i|``, shape ``(N,)``."""
        return self.table.degrees
