"""pygame drawing of the formation env: robots, graph edges, the desired shape's ghost and sensing discs."""

from __future__ import annotations

from typing import Any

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


def to_pixels(p: NDArray[np.float64], centre: NDArray[np.float64], scale: float) -> NDArray[np.int64]:
    """World points ``(..., 2)`` as pixel coordinates of the ``SIZE x SIZE`` frame (``y`` up) centred on ``centre``."""
    out = (np.asarray(p, dtype=np.float64) - centre) * scale + SIZE / 2
    out[..., 1] = SIZE - out[..., 1]
    return np.round(out).astype(np.int64)


class FormationCanvas:
    """The formation renderers' pygame surface: a window paced at ``fps`` for ``human`` (titled ``caption``),
    an offscreen surface otherwise (no display needed: headless ``rgb_array``)."""

    def __init__(self, caption: str, human: bool, fps: int) -> None:
        import pygame

        self.pygame = pygame
        self.human = human
        self.fps = fps
        if human:
            pygame.display.init()
            pygame.display.set_caption(caption)
            self.surface = pygame.display.set_mode((SIZE, SIZE))
        else:
            self.surface = pygame.Surface((SIZE, SIZE))
        self.clock = pygame.time.Clock() if human else None

    def _formation(
        self,
        qp: NDArray[np.int64],
        gp: NDArray[np.int64],
        edges: Any,
        collided: NDArray[np.bool_],
        r_robot: int,
    ) -> None:
        """The graph edges on the ghost ``gp`` and on the robots ``qp`` (pixels), the ghost's discs, the robots."""
        pg, s = self.pygame, self.surface
        for i, j in edges:
            pg.draw.line(s, GHOST, gp[i].tolist(), gp[j].tolist(), 1)
            pg.draw.line(s, EDGE, qp[i].tolist(), qp[j].tolist(), 1)
        for p in gp:
            pg.draw.circle(s, GHOST, p.tolist(), r_robot, width=1)
        for p, hit in zip(qp, collided):
            pg.draw.circle(s, COLLIDED if hit else ROBOT, p.tolist(), r_robot)

    def _present(self) -> NDArray[np.uint8] | None:
        """Show the frame (``human``) or return it, ``(SIZE, SIZE, 3)`` uint8."""
        pg = self.pygame
        if self.human:
            pg.event.pump()
            pg.display.flip()
            assert self.clock is not None
            self.clock.tick(self.fps)
            return None
        return np.transpose(pg.surfarray.array3d(self.surface), (1, 0, 2)).astype(np.uint8)

    def close(self) -> None:
        if self.human:
            self.pygame.display.quit()


class FormationRenderer(FormationCanvas):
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
        self.config = config
        super().__init__(f"formation_v0: {config.spec.name}", human, fps)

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

        s = self.surface
        s.fill(BACKGROUND)
        qp, gp = to_pixels(q, centre, scale), to_pixels(ghost, centre, scale)
        r_sense = max(1, round(spec.sensing_range * scale))
        r_robot = max(2, round(spec.robot_radius * scale))
        for p in qp:
            pg.draw.circle(s, SENSING, p.tolist(), r_sense, width=1)
        self._formation(qp, gp, spec.edges, collided, r_robot)
        return self._present()
