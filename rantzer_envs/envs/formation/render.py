"""pygame drawing of the formation env: robots, graph edges, the desired shape's ghost and sensing discs."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.formation.config import FormationConfig

SIZE = 640
BACKGROUND = (250, 250, 250)
EDGE = (120, 120, 120)
GHOST = (90, 170, 90)
SENSING = (200, 210, 235)
ROBOT = (40, 90, 200)
COLLIDED = (220, 40, 40)


class FormationRenderer:
    """Draws frames of ``SIZE x SIZE`` pixels; a window for ``human``, an offscreen surface otherwise.

    The offscreen surface needs no display (headless ``rgb_array``). The view is the bounding box of the
    robots, the ghost and the arena, grown by the sensing range.

    Parameters
    ----------
    config : FormationConfig
    human : bool
        Open a window and pace frames at ``fps``.
    fps : int
    """

    def __init__(self, config: FormationConfig, human: bool, fps: int) -> None:
        import pygame

        self.pygame = pygame
        self.config = config
        self.human = human
        self.fps = fps
        if human:
            pygame.display.init()
            pygame.display.set_caption(f"formation_v0: {config.spec.name}")
            self.surface = pygame.display.set_mode((SIZE, SIZE))
        else:
            self.surface = pygame.Surface((SIZE, SIZE))
        self.clock = pygame.time.Clock() if human else None

    def draw(self, q: NDArray[np.float64], collided: NDArray[np.bool_]) -> NDArray[np.uint8] | None:
        """Draw the robots at ``q`` ``(N, 2)``; returns ``(SIZE, SIZE, 3)`` uint8 unless ``human``."""
        pg = self.pygame
        spec = self.config.spec
        ghost = spec.desired + q.mean(axis=0)
        pts = np.concatenate([q, ghost])
        lo = pts.min(axis=0) - spec.sensing_range - spec.robot_radius
        hi = pts.max(axis=0) + spec.sensing_range + spec.robot_radius
        if spec.arena is not None:
            lo = np.minimum(lo, spec.arena[0])
            hi = np.maximum(hi, spec.arena[1])
        span = float(np.max(hi - lo))
        scale = SIZE / span
        centre = 0.5 * (lo + hi)

        def px(p: NDArray[np.float64]) -> NDArray[np.int64]:
            out = (p - centre) * scale + SIZE / 2
            out[..., 1] = SIZE - out[..., 1]
            return np.round(out).astype(np.int64)

        s = self.surface
        s.fill(BACKGROUND)
        qp, gp = px(q), px(ghost)
        r_sense = max(1, round(spec.sensing_range * scale))
        r_robot = max(2, round(spec.robot_radius * scale))
        for p in qp:
            pg.draw.circle(s, SENSING, p.tolist(), r_sense, width=1)
        for i, j in spec.edges:
            pg.draw.line(s, GHOST, gp[i].tolist(), gp[j].tolist(), 1)
            pg.draw.line(s, EDGE, qp[i].tolist(), qp[j].tolist(), 1)
        for p in gp:
            pg.draw.circle(s, GHOST, p.tolist(), r_robot, width=1)
        for p, hit in zip(qp, collided):
            pg.draw.circle(s, COLLIDED if hit else ROBOT, p.tolist(), r_robot)
        if self.human:
            pg.event.pump()
            pg.display.flip()
            assert self.clock is not None
            self.clock.tick(self.fps)
            return None
        return np.transpose(pg.surfarray.array3d(s), (1, 0, 2)).astype(np.uint8)

    def close(self) -> None:
        if self.human:
            self.pygame.display.quit()
