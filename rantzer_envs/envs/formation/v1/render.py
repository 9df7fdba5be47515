"""pygame drawing of ``formation_v1``: arena, obstacles, graph edges, the goal slots or the shape's ghost, robots."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.formation.render import BACKGROUND, SIZE, FormationCanvas, to_pixels
from rantzer_envs.envs.formation.v1.config import FormationV1Config

OBSTACLE = (110, 110, 110)
WALL = (30, 30, 30)
TRAIL = (150, 170, 220)


class FormationV1Renderer(FormationCanvas):
    """Frames of ``SIZE x SIZE`` pixels of one row of the engine; a window for ``human``, offscreen otherwise."""

    def __init__(self, config: FormationV1Config, human: bool, fps: int) -> None:
        self.config = config
        super().__init__(f"formation_v1: {config.spec.name}", human, fps)

    def draw(self, engine: Any, row: int, trail: NDArray[np.float64] | None = None) -> NDArray[np.uint8] | None:
        """Draw row ``row`` of ``engine`` (a ``FormationBatch``), with the robots' ``trail`` ``(T, N, 2)`` if
        given; ``(SIZE, SIZE, 3)`` uint8 unless ``human``."""
        pg = self.pygame
        cfg = self.config
        q = engine.positions[row]
        desired = engine.desired[row]
        ghost = desired + (engine.goals[row] if cfg.task == "goal" else q.mean(axis=0))
        (x0, y0), (x1, y1) = cfg.arena
        lo, hi = np.array([x0, y0]), np.array([x1, y1])
        span = float(np.max(hi - lo)) * 1.04
        scale = SIZE / span
        centre = 0.5 * (lo + hi)

        def px(p: NDArray[np.float64]) -> NDArray[np.int64]:
            return to_pixels(p, centre, scale)

        s = self.surface
        s.fill(BACKGROUND)
        a, b = px(lo), px(hi)
        pg.draw.rect(s, WALL, pg.Rect(int(a[0]), int(b[1]), int(b[0] - a[0]), int(a[1] - b[1])), width=2)
        for cx, cy, r in engine.obstacles[row]:
            pg.draw.circle(s, OBSTACLE, px(np.array([cx, cy])).tolist(), max(1, round(r * scale)))
        qp, gp = px(q), px(ghost)
        if trail is not None and len(trail) > 1:
            tp = px(np.asarray(trail, dtype=np.float64))
            for i in range(tp.shape[1]):
                pg.draw.lines(s, TRAIL, False, tp[:, i].tolist(), 1)
        r_robot = max(2, round(cfg.spec.robot_radius * scale))
        self._formation(qp, gp, engine.edges_of(row), engine._collided[row], r_robot)
        return self._present()
