"""The pymunk world: the one module that owns a ``pymunk.Space`` (nothing else imports pymunk).

Obstacles are static circles, arena walls static segments, robots kinematic discs. Motion is resolved
by *swept* queries (pymunk segment queries: against a copy of the static geometry grown by the robot
radius, see ``World._inflated_statics``, and robot against robot with a radius), so no step can tunnel
through an obstacle or another robot at any ``dt`` or speed: a robot that would touch something stops
just before the first contact and is flagged as collided.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

STATIC_CATEGORY = 0b01
ROBOT_CATEGORY = 0b10
_STATIC_ONLY = pymunk.ShapeFilter(mask=STATIC_CATEGORY)
_ROBOTS_ONLY = pymunk.ShapeFilter(mask=ROBOT_CATEGORY)

#: Above this many obstacles the swept-query space uses pymunk's spatial hash instead of its box tree
#: (measured at 10^4 discs: 2.0 us against 4.6 us per query; the same below about a hundred).
HASH_LIMIT = 64

#: Distance kept from a surface when a swept motion stops at contact (length units).
CONTACT_SKIN = 1e-9


class World:
    """Static circular obstacles, optional arena walls and ``num_robots`` kinematic disc robots.

    Parameters
    ----------
    centers : array, shape (M, 2)
        Obstacle centres.
    radii : array, shape (M,)
        Obstacle radii (not inflated: the robots' own radius is used in every query).
    robot_radius : float
        Radius of every robot disc; 0 is a point robot and stays exact.
    num_robots : int
        Number of robot discs.
    arena : ((xmin, ymin), (xmax, ymax)), optional
        Adds four wall segments.
    """

    def __init__(
        self,
        centers: ArrayLike,
        radii: ArrayLike,
        robot_radius: float = 0.0,
        num_robots: int = 1,
        arena: tuple[tuple[float, float], tuple[float, float]] | None = None,
    ) -> None:
        self.space = pymunk.Space()
        self.robot_radius = float(robot_radius)
        self.centers = np.array(centers, dtype=np.float64).reshape(-1, 2)
        self.radii = np.array(radii, dtype=np.float64).reshape(-1)
        self.arena = arena
        static_filter = pymunk.ShapeFilter(categories=STATIC_CATEGORY)
        self._circles = self._add_circles(self.space, 0.0)
        self._inflated_circles: list[pymunk.Circle] = []  # those of the swept-query space, if it is another
        if arena is not None:
            (x0, y0), (x1, y1) = arena
            corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            for a, b in zip(corners, corners[1:] + corners[:1]):
                wall = pymunk.Segment(self.space.static_body, a, b, 0.0)
                wall.filter = static_filter
                self.space.add(wall)
        robot_filter = pymunk.ShapeFilter(categories=ROBOT_CATEGORY)
        self.bodies: list[pymunk.Body] = []
        self.robot_shapes: list[pymunk.Circle] = []
        for _ in range(num_robots):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            # A point robot still needs a shape for robot-robot queries; radius 0 circles are valid.
            shape = pymunk.Circle(body, self.robot_radius)
            shape.filter = robot_filter
            self.space.add(body, shape)
            self.bodies.append(body)
            self.robot_shapes.append(shape)
        self._robot_index: dict[pymunk.Shape, int] = {shape: k for k, shape in enumerate(self.robot_shapes)}
        self._sweep_space = self._inflated_statics() if self.robot_radius > 0.0 else self.space
        self._sweep_circles = self._circles if self._sweep_space is self.space else self._inflated_circles
        self._hashed = False
        self._hash_if_large()

    def _hash_if_large(self) -> None:
        """Above :data:`HASH_LIMIT` obstacles the swept queries use a spatial hash (the cost then does not
        depend on ``M``)."""
        if len(self.radii) > HASH_LIMIT and not self._hashed:
            dim = 2.0 * float(np.mean(self.radii)) + 2.0 * self.robot_radius
            self._sweep_space.use_spatial_hash(max(dim, 1e-3), 10 * len(self.radii))
            self._hashed = True

    def _add_circles(self, space: pymunk.Space, grow: float) -> list[pymunk.Circle]:
        """The obstacles as static circles of ``space``, their radii grown by ``grow``."""
        static_filter = pymunk.ShapeFilter(categories=STATIC_CATEGORY)
        shapes = []
        for (cx, cy), r in zip(self.centers.tolist(), self.radii.tolist()):
            shape = pymunk.Circle(space.static_body, r + grow, (cx, cy))
            shape.filter = static_filter
            shapes.append(shape)
        if shapes:
            space.add(*shapes)
        return shapes

    def set_obstacles(self, centers: ArrayLike, radii: ArrayLike) -> None:
        """Replace the obstacles (the walls and robots stay): the world then answers every query as a new
        ``World`` of these obstacles would, without building the spaces again."""
        self.centers = np.array(centers, dtype=np.float64).reshape(-1, 2)
        self.radii = np.array(radii, dtype=np.float64).reshape(-1)
        if self._circles:
            self.space.remove(*self._circles)
        if self._sweep_space is not self.space and self._sweep_circles:
            self._sweep_space.remove(*self._sweep_circles)
        self._circles = self._add_circles(self.space, 0.0)
        if self._sweep_space is self.space:
            self._sweep_circles = self._circles
        else:
            self._sweep_circles = self._inflated_circles = self._add_circles(self._sweep_space, self.robot_radius)
        self._hash_if_large()

    def _inflated_statics(self) -> pymunk.Space:
        """Static geometry grown by the robot radius, for swept queries with a point.

        pymunk's ``segment_query_first(a, b, radius)`` misses shapes whose bounding box the centre line
        ``a -> b`` does not cross (its spatial index ignores ``radius``; e.g. a disc robot sliding along a
        wall, or passing an obstacle's corner of its box). A disc of radius ``rho`` against a circle of
        radius ``r`` is exactly a point against a circle of radius ``r + rho``, and against a wall a point
        against the wall segment of radius ``rho``; those shapes' boxes contain them, so a radius-0 query
        is exact.
        """
        space = pymunk.Space()
        rho = self.robot_radius
        static_filter = pymunk.ShapeFilter(categories=STATIC_CATEGORY)
        self._inflated_circles = self._add_circles(space, rho)
        if self.arena is not None:
            (x0, y0), (x1, y1) = self.arena
            corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            for a, b in zip(corners, corners[1:] + corners[:1]):
                wall = pymunk.Segment(space.static_body, a, b, rho)
                wall.filter = static_filter
                space.add(wall)
        return space

    @property
    def num_robots(self) -> int:
        return len(self.bodies)

    def set_positions(self, q: ArrayLike) -> None:
        """Place the robots at ``q`` ``(N, 2)`` and reindex them for queries."""
        qa = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        for body, p in zip(self.bodies, qa):
            body.position = (float(p[0]), float(p[1]))
            self.space.reindex_shapes_for_body(body)

    @property
    def positions(self) -> FloatArray:
        """Robot positions, shape ``(N, 2)`` (a new array)."""
        return np.array([tuple(b.position) for b in self.bodies], dtype=np.float64).reshape(-1, 2)

    def sweep_static(self, start: ArrayLike, delta: ArrayLike) -> float:
        """Fraction in ``[0, 1]`` of the motion ``start -> start + delta`` before a robot disc touches static
        geometry (1.0 when the whole motion is free)."""
        s = np.asarray(start, dtype=np.float64)
        e = s + np.asarray(delta, dtype=np.float64)
        hit = self._sweep_space.segment_query_first(
            (float(s[0]), float(s[1])), (float(e[0]), float(e[1])), 0.0, _STATIC_ONLY
        )
        return 1.0 if hit is None else float(hit.alpha)

    def sweep_static_xy(self, x: float, y: float, dx: float, dy: float) -> float:
        """:meth:`sweep_static` on plain floats (the single-robot env's per-step fast path)."""
        hit = self._sweep_space.segment_query_first((x, y), (x + dx, y + dy), 0.0, _STATIC_ONLY)
        return 1.0 if hit is None else float(hit.alpha)

    def place_robot_xy(self, i: int, x: float, y: float) -> None:
        """:meth:`set_robot` on plain floats."""
        body = self.bodies[i]
        body.position = (x, y)
        self.space.reindex_shapes_for_body(body)

    def sweep_robot_pair(self, i: int, j: int, delta_i: ArrayLike, delta_j: ArrayLike) -> float:
        """Fraction in ``[0, 1]`` of a simultaneous motion before robots ``i`` and ``j`` touch.

        Robot ``i``'s motion relative to ``j`` is swept against ``j``'s shape (pymunk shape query).
        """
        qi = np.asarray(self.bodies[i].position, dtype=np.float64)
        rel = np.asarray(delta_i, dtype=np.float64) - np.asarray(delta_j, dtype=np.float64)
        end = qi + rel
        hit = self.robot_shapes[j].segment_query(
            (float(qi[0]), float(qi[1])), (float(end[0]), float(end[1])), self.robot_radius
        )
        return 1.0 if hit is None or hit.shape is None else float(hit.alpha)

    def robots_near(self, i: int, reach: float) -> list[int]:
        """Robots other than ``i`` whose discs intersect the box of half-size ``reach`` around robot ``i``
        (pymunk's spatial index; the broad phase for sensing and collisions)."""
        x, y = self.bodies[i].position
        box = pymunk.BB(x - reach, y - reach, x + reach, y + reach)
        me = self.robot_shapes[i]
        return sorted(self._robot_index[s] for s in self.space.bb_query(box, _ROBOTS_ONLY) if s is not me)

    def move_robot(self, i: int, delta: ArrayLike) -> tuple[FloatArray, bool]:
        """Move robot ``i`` by ``delta`` against static geometry; stop before first contact.

        Returns
        -------
        position : ndarray, shape (2,)
            The new position (also applied to the world).
        collided : bool
            True if the motion was stopped by a contact.
        """
        start = np.asarray(self.bodies[i].position, dtype=np.float64)
        d = np.asarray(delta, dtype=np.float64)
        alpha = self.sweep_static(start, d)
        collided = alpha < 1.0
        new = start + self.safe_fraction(alpha, d) * d
        self.set_robot(i, new)
        return new, collided

    @staticmethod
    def safe_fraction(alpha: float, delta: ArrayLike) -> float:
        """``alpha`` backed off by :data:`CONTACT_SKIN` along ``delta`` (1.0 stays 1.0)."""
        if alpha >= 1.0:
            return 1.0
        length = float(np.hypot(*np.asarray(delta, dtype=np.float64)))
        if length == 0.0:
            return 0.0
        return max(0.0, alpha - CONTACT_SKIN / length)

    def set_robot(self, i: int, q: ArrayLike) -> None:
        """Place robot ``i`` at ``q`` ``(2,)`` and reindex it."""
        body = self.bodies[i]
        qa = np.asarray(q, dtype=np.float64)
        body.position = (float(qa[0]), float(qa[1]))
        self.space.reindex_shapes_for_body(body)

    def static_clearance(self, q: ArrayLike, max_distance: float = 1e9) -> float:
        """Distance from a robot disc at ``q`` to the nearest static surface (negative if overlapping)."""
        qa = np.asarray(q, dtype=np.float64)
        info = self.space.point_query_nearest((float(qa[0]), float(qa[1])), max_distance, _STATIC_ONLY)
        if info is None:
            return float(max_distance)
        return float(info.distance) - self.robot_radius

    def ray_cast(self, origin: ArrayLike, directions: Sequence[ArrayLike] | ArrayLike, max_range: float) -> FloatArray:
        """Lidar: distance along unit directions ``(R, 2)`` to static geometry, capped at ``max_range``."""
        o = np.asarray(origin, dtype=np.float64)
        dirs = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
        out = np.full(len(dirs), float(max_range))
        start = (float(o[0]), float(o[1]))
        for k, u in enumerate(dirs):
            end = (float(o[0] + u[0] * max_range), float(o[1] + u[1] * max_range))
            hit = self.space.segment_query_first(start, end, 0.0, _STATIC_ONLY)
            if hit is not None:
                out[k] = hit.alpha * max_range
        return out
