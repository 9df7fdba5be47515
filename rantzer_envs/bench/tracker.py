"""Per-episode bookkeeping of a batch of rollouts: outcome, path, effort, clearance and the stall detector.

The outcomes and their order (``success``, ``collision``, ``stalled`` - at rest, creeping, or oscillating in
a box -, ``timeout``) are those of ``docs/bench.md``, "Outcomes"; confinement is checked every
:data:`CONFINE_EVERY` steps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.profile import FloatArray

BoolArray = NDArray[np.bool_]
OUTCOME_NAMES = ("running", "success", "collision", "stalled", "timeout")
RUNNING, SUCCESS, COLLISION, STALLED, TIMEOUT = range(5)
#: Steps between two confinement checks.
CONFINE_EVERY = 10


class Tracker:
    """Bookkeeping for ``B`` episodes stepped together from ``positions (B, R, 2)``: an episode is stalled after
    ``window`` steps under ``stall_speed`` (length / time) without progress, or ``confine_window`` steps in a box
    of side ``confine_side`` (0: no such test); ``clearance`` and ``distance`` (B,) are the initial ones, and the
    trajectories of the ``record`` rows are kept."""

    def __init__(
        self,
        positions: FloatArray,
        *,
        dt: float,
        stall_speed: float,
        window: int,
        confine_side: float = 0.0,
        confine_window: int = 100,
        clearance: FloatArray,
        distance: FloatArray,
        record: BoolArray,
        stall_turn: float = 0.0,
        heading: FloatArray | None = None,
    ) -> None:
        q = np.array(positions, dtype=np.float64)
        self.batch = q.shape[0]
        self.dt = dt
        self.window = window
        self.stall_step = stall_speed * dt
        # robots with a heading: a step that turns one by this much (rad) is not a step at rest
        self.turn_step = stall_turn * dt
        self.heading = None if heading is None else np.array(heading, dtype=np.float64).reshape(q.shape[:2])
        self.slow = np.zeros(self.batch, dtype=np.int64)
        self.progress_min = 0.5 * stall_speed * window * dt
        self.distance = np.array(distance, dtype=np.float64).reshape(self.batch)
        self.streak_distance = self.distance.copy()  # goal distance when the current slow streak began
        self.status = np.full(self.batch, RUNNING, dtype=np.int64)
        self.steps = np.zeros(self.batch, dtype=np.int64)
        self.path = np.zeros(self.batch)
        self.effort = np.zeros(self.batch)
        self.returns = np.zeros(self.batch)
        self.min_clearance = np.array(clearance, dtype=np.float64)
        self.last = q
        self.t = 0
        self.confine_side = confine_side
        self.ring = np.repeat(q[None], confine_window, axis=0)  # (W, B, R, 2) last positions
        self.dist_ring = np.repeat(self.distance[None], confine_window, axis=0)  # (W, B) their goal distances
        # half the stall speed over half the window
        self.confine_progress = 0.25 * stall_speed * confine_window * dt
        self.record = np.asarray(record, dtype=bool)
        self.trajectories: list[list[FloatArray]] = [[q[b].copy()] if k else [] for b, k in enumerate(self.record)]

    @property
    def active(self) -> BoolArray:
        """Episodes still running, shape ``(B,)``."""
        return self.status == RUNNING

    def update(
        self,
        positions: FloatArray,
        success: BoolArray,
        collision: BoolArray,
        truncated: BoolArray,
        clearance: FloatArray,
        distance: FloatArray,
        reward: FloatArray | None = None,
        heading: FloatArray | None = None,
    ) -> None:
        """Account one env step of the running episodes (and its ``reward``, summed into ``returns``; ``heading``
        ``(B, R)``, robots with a heading); finished ones are left untouched."""
        act = self.active
        if reward is not None:
            self.returns[act] += np.asarray(reward, dtype=np.float64).reshape(self.batch)[act]
        q = np.asarray(positions, dtype=np.float64)
        dist = np.asarray(distance, dtype=np.float64).reshape(self.batch)
        step2 = ((q - self.last) ** 2).sum(axis=-1)  # (B, R) squared displacements
        delta = np.sqrt(step2)
        self.path[act] += delta.sum(axis=-1)[act]
        self.effort[act] += step2.sum(axis=-1)[act] / self.dt
        self.steps[act] += 1
        self.min_clearance[act] = np.minimum(self.min_clearance, clearance)[act]
        self.last = np.where(act[:, None, None], q, self.last)
        self.t += 1
        self.ring[self.t % self.ring.shape[0]] = self.last
        self.dist_ring[self.t % self.ring.shape[0]] = np.where(act, dist, self.distance)
        for b in np.flatnonzero(act & self.record):
            self.trajectories[b].append(q[b].copy())
        slow = np.max(delta, axis=-1) < self.stall_step
        if heading is not None and self.heading is not None:
            theta = np.asarray(heading, dtype=np.float64).reshape(self.heading.shape)
            turn = np.abs(np.angle(np.exp(1j * (theta - self.heading))))  # wrapped to [0, pi]
            slow &= np.max(turn, axis=-1) < self.turn_step  # turning in place is not coming to rest
            self.heading = np.where(act[:, None], theta, self.heading)
        fresh = act & slow & (self.slow == 0)
        self.streak_distance[fresh] = self.distance[fresh]
        self.slow[act] = np.where(slow, self.slow + 1, 0)[act]
        self.distance[act] = dist[act]
        full = act & (self.slow >= self.window)
        creeping = full & (self.streak_distance - self.distance >= self.progress_min)
        self.slow[creeping] = 0  # a steady approach: start a new window
        stalled = (full & ~creeping) | self._confined()
        s = np.asarray(success, dtype=bool)
        c = np.asarray(collision, dtype=bool) & ~s
        st = stalled & ~s & ~c
        t = np.asarray(truncated, dtype=bool) & ~s & ~c & ~st
        self.status[act & s] = SUCCESS
        self.status[act & c] = COLLISION
        self.status[act & st] = STALLED
        self.status[act & t] = TIMEOUT

    def _confined(self) -> BoolArray:
        """Rows whose robots all stayed in a box of side ``confine_side`` over the ring, shape ``(B,)``."""
        w = self.ring.shape[0]
        if self.confine_side <= 0 or self.t < w or self.t % CONFINE_EVERY:
            return np.zeros(self.batch, dtype=bool)
        spread = np.ptp(self.ring, axis=0)  # (B, R, 2)
        d = self.dist_ring[(self.t + 1 + np.arange(w)) % w]  # chronological, (W, B)
        progress = d[: w // 2].min(axis=0) - d[w // 2 :].min(axis=0)  # robust to oscillating distances
        return (np.max(spread, axis=(-2, -1)) <= self.confine_side) & (progress < self.confine_progress)

    def finish(self) -> None:
        """Mark every still running episode as a timeout (the step budget is spent)."""
        self.status[self.active] = TIMEOUT

    def outcome(self, b: int) -> str:
        """Outcome name of episode ``b``."""
        return OUTCOME_NAMES[int(self.status[b])]

    def trajectory(self, b: int) -> FloatArray | None:
        """Recorded positions of episode ``b``, shape ``(T + 1, R, 2)``, or None."""
        return np.stack(self.trajectories[b]) if self.record[b] else None
