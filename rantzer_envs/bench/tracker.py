"""Per-episode bookkeeping of a batch of rollouts: outcome, path, effort, clearance and the stall detector.

Outcomes (``docs/bench.md``), decided in this order at every step:

* ``success`` - the env reports ``is_success`` (goal reached / formation reached);
* ``collision`` - the env reports a collision;
* ``stalled`` - the speed of every robot stayed below ``stall_speed`` for ``window`` consecutive steps
  while the goal is not reached: a trap (a spurious minimum or a saddle the policy cannot leave) or a
  policy that stopped;
* ``timeout`` - ``max_steps`` steps (or the env's truncation) without any of the above.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.profile import FloatArray

BoolArray = NDArray[np.bool_]
OUTCOME_NAMES = ("running", "success", "collision", "stalled", "timeout")
RUNNING, SUCCESS, COLLISION, STALLED, TIMEOUT = range(5)


class Tracker:
    """Bookkeeping for ``B`` episodes stepped together.

    Parameters
    ----------
    positions : array, shape (B, R, 2)
        Initial positions of the ``R`` robots of every episode.
    dt : float
        Env time step.
    stall_speed : float
        Speed (length / time) under which an episode is stalled when it stays under it ``window`` steps.
    window : int
        Steps of the stall window.
    clearance : array, shape (B,)
        Initial surface distance to the nearest obstacle, wall or robot.
    record : array of bool, shape (B,)
        Episodes whose trajectory is kept.
    """

    def __init__(
        self,
        positions: FloatArray,
        *,
        dt: float,
        stall_speed: float,
        window: int,
        clearance: FloatArray,
        record: BoolArray,
    ) -> None:
        q = np.array(positions, dtype=np.float64)
        self.batch = q.shape[0]
        self.dt = dt
        self.window = window
        self.stall_step = stall_speed * dt
        self.slow = np.zeros(self.batch, dtype=np.int64)
        self.status = np.full(self.batch, RUNNING, dtype=np.int64)
        self.steps = np.zeros(self.batch, dtype=np.int64)
        self.path = np.zeros(self.batch)
        self.effort = np.zeros(self.batch)
        self.min_clearance = np.array(clearance, dtype=np.float64)
        self.last = q
        self.record = np.asarray(record, dtype=bool)
        self.trajectories: list[list[FloatArray]] = [[q[b].copy()] if self.record[b] else [] for b in range(self.batch)]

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
    ) -> None:
        """Account one env step of the running episodes; finished ones are left untouched."""
        act = self.active
        q = np.asarray(positions, dtype=np.float64)
        delta = np.linalg.norm(q - self.last, axis=-1)  # (B, R)
        self.path[act] += delta.sum(axis=-1)[act]
        self.effort[act] += (delta**2).sum(axis=-1)[act] / self.dt
        self.steps[act] += 1
        self.min_clearance[act] = np.minimum(self.min_clearance, clearance)[act]
        self.last = np.where(act[:, None, None], q, self.last)
        for b in np.flatnonzero(act & self.record):
            self.trajectories[b].append(q[b].copy())
        slow = np.max(delta, axis=-1) < self.stall_step
        self.slow[act] = np.where(slow, self.slow + 1, 0)[act]
        stalled = self.slow >= self.window
        s = np.asarray(success, dtype=bool)
        c = np.asarray(collision, dtype=bool) & ~s
        st = stalled & ~s & ~c
        t = np.asarray(truncated, dtype=bool) & ~s & ~c & ~st
        self.status[act & s] = SUCCESS
        self.status[act & c] = COLLISION
        self.status[act & st] = STALLED
        self.status[act & t] = TIMEOUT

    def finish(self) -> None:
        """Mark every still running episode as a timeout (the step budget is spent)."""
        self.status[self.active] = TIMEOUT

    def outcome(self, b: int) -> str:
        """Outcome name of episode ``b``."""
        return OUTCOME_NAMES[int(self.status[b])]

    def trajectory(self, b: int) -> FloatArray | None:
        """Recorded positions of episode ``b``, shape ``(T + 1, R, 2)``, or None."""
        return np.stack(self.trajectories[b]) if self.record[b] else None
