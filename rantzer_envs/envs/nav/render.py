"""Rendering of RantzerNav with pygame: ``rgb_array`` offscreen (no display needed) and a ``human`` window.

Draws the arena, the optional potential heat map ``phi`` for a gain ``heatmap_k_a`` (log colour scale),
the repulsion zones ``beta_o < d``, the obstacles, the goal with its tolerance, the sensing range around
the robot, the trail and the robot.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.navigation import phi
from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.scenes.model import NavScene, Point

Arena = tuple[Point, Point]

BACKGROUND = (250, 250, 247)
OBSTACLE = (70, 70, 80)
ZONE = (235, 150, 120)
GOAL = (40, 160, 70)
ROBOT = (30, 90, 200)
TRAIL = (90, 130, 220)
SENSING = (120, 160, 230)
WALL = (30, 30, 30)
#: Pixels of empty border around the arena.
BORDER = 8


def heatmap_rgb(scene: NavScene, arena: Arena, k_a: float, size: int) -> NDArray[np.uint8]:
    """``phi`` of ``scene`` at gain ``k_a`` on a ``size x size`` grid over ``arena``, RGB ``(size, size, 3)``.

    Row 0 is the top of the arena (largest y). Colours run from dark blue (low) to yellow (high) on
    ``log(1 + phi - min phi)``; the inside of obstacles is grey.
    """
    (x0, y0), (x1, y1) = arena
    xs = np.linspace(x0, x1, size)
    ys = np.linspace(y1, y0, size)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        values = phi(grid, scene.goal, k_a, scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    finite = np.isfinite(values)
    out = np.full((size, size, 3), 160, dtype=np.uint8)
    if not finite.any():
        return out
    v = np.log1p(values[finite] - values[finite].min())
    t = v / max(float(v.max()), 1e-12)
    # A short blue -> teal -> yellow ramp.
    r = np.interp(t, [0.0, 0.5, 1.0], [30, 60, 250])
    g = np.interp(t, [0.0, 0.5, 1.0], [40, 170, 230])
    b = np.interp(t, [0.0, 0.5, 1.0], [110, 170, 80])
    out[finite] = np.stack([r, g, b], axis=-1).astype(np.uint8)
    return out


class NavRenderer:
    """Draws one RantzerNav state; ``mode`` is ``"rgb_array"`` (returns frames) or ``"human"`` (a window)."""

    def __init__(self, config: NavConfig, sensing_range: float, mode: str, fps: int) -> None:
        import pygame  # rgb_array draws on an offscreen Surface: no display, no video driver needed

        self._pygame = pygame
        self.mode = mode
        self.size = config.render_size
        self.heatmap_k_a = config.heatmap_k_a
        self.sensing_range = sensing_range
        self.fps = fps
        self._window: Any = None
        self._clock: Any = None
        self._background: Any = None
        self._scale = 1.0
        self._arena: Arena = ((0.0, 0.0), (1.0, 1.0))
        if mode == "human":
            self._open_window()

    def _open_window(self) -> None:
        pg = self._pygame
        pg.display.init()
        self._window = pg.display.set_mode((self.size, self.size))
        pg.display.set_caption("RantzerNav")
        self._clock = pg.time.Clock()

    def _px(self, p: Point) -> tuple[int, int]:
        (x0, _), (_, y1) = self._arena
        return (round(BORDER + (p[0] - x0) * self._scale), round(BORDER + (y1 - p[1]) * self._scale))

    def set_scene(self, scene: NavScene, arena: Arena) -> None:
        """Pre-draw the static layer of a scene (heat map, zones, obstacles, goal, walls)."""
        pg = self._pygame
        self._arena = arena
        (x0, y0), (x1, y1) = arena
        inner = self.size - 2 * BORDER
        self._scale = inner / max(x1 - x0, y1 - y0)
        surf = pg.Surface((self.size, self.size))
        surf.fill(BACKGROUND)
        if self.heatmap_k_a is not None:
            side = round(inner)
            rgb = heatmap_rgb(scene, arena, self.heatmap_k_a, side)
            surf.blit(pg.surfarray.make_surface(np.ascontiguousarray(rgb.transpose(1, 0, 2))), (BORDER, BORDER))
        zones = scene.zone_radii().tolist() if scene.obstacles else []
        for (cx, cy), zone in zip(scene.centers.tolist(), zones):
            pg.draw.circle(surf, ZONE, self._px((cx, cy)), max(1, round(zone * self._scale)), width=1)
        for (cx, cy), r in zip(scene.centers.tolist(), scene.radii.tolist()):
            pg.draw.circle(surf, OBSTACLE, self._px((cx, cy)), max(1, round(r * self._scale)))
        pg.draw.circle(surf, GOAL, self._px(scene.goal), max(3, round(0.1 * self._scale)))
        corner = self._px((x0, y1))
        pg.draw.rect(surf, WALL, pg.Rect(corner, (round((x1 - x0) * self._scale), round((y1 - y0) * self._scale))), 2)
        self._background = surf
        self._robot_radius = scene.robot_radius

    def draw(self, q: Point, trail: list[Point]) -> NDArray[np.uint8] | None:
        """The frame ``(size, size, 3)`` uint8 (``rgb_array``); None after showing it (``human``)."""
        pg = self._pygame
        frame = self._background.copy()
        centre = self._px(q)
        pg.draw.circle(frame, SENSING, centre, max(1, round(self.sensing_range * self._scale)), width=1)
        if len(trail) >= 2:
            pg.draw.lines(frame, TRAIL, False, [self._px(p) for p in trail], 2)
        pg.draw.circle(frame, ROBOT, centre, max(3, round(self._robot_radius * self._scale)))
        if self.mode == "human":
            if not pg.display.get_init() or pg.display.get_surface() is None:
                self._open_window()  # another env closed the (process-wide) pygame display
            pg.event.pump()
            self._window.blit(frame, (0, 0))
            pg.display.flip()
            self._clock.tick(self.fps)
            return None
        return np.ascontiguousarray(np.transpose(pg.surfarray.array3d(frame), (1, 0, 2)))

    def close(self) -> None:
        if self._window is not None:
            self._pygame.display.quit()
            self._window = None
