"""Outcome rules of the tracker: success, collision, stalled (slow for a window), timeout; path and effort."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.bench.tracker import Tracker


def _tracker(batch: int, window: int = 3) -> Tracker:
    return Tracker(
        np.zeros((batch, 1, 2)),
        dt=0.1,
        stall_speed=0.01,
        window=window,
        clearance=np.ones(batch),
        distance=np.full(batch, 5.0),
        record=np.array([True] + [False] * (batch - 1)),
    )


def test_outcomes_and_bookkeeping() -> None:
    t = _tracker(4)
    no = np.zeros(4, dtype=bool)
    pos = np.zeros((4, 1, 2))
    for step in range(5):
        pos = pos.copy()
        pos[0, 0, 0] += 0.1  # row 0 moves at speed 1
        pos[2, 0, 0] += 0.1
        pos[3, 0, 1] += 0.0005  # row 3 creeps at 0.005 < 0.01: stalls after 3 steps
        success = no.copy()
        collision = no.copy()
        if step == 1:
            success[0] = True
            collision[0] = True  # success wins over collision on the same step
        if step == 2:
            collision[2] = True
        t.update(pos, success, collision, no, np.full(4, 0.5 - 0.1 * step), np.full(4, 5.0))
    t.finish()
    assert [t.outcome(b) for b in range(4)] == ["success", "stalled", "collision", "stalled"]
    assert t.steps.tolist() == [2, 3, 3, 3]
    assert t.path[0] == pytest.approx(0.2) and t.path[2] == pytest.approx(0.3)
    assert t.effort[0] == pytest.approx(2 * 0.1**2 / 0.1)  # sum |v|^2 dt with |v| = 1
    assert t.min_clearance[0] == pytest.approx(0.4) and t.min_clearance[1] == pytest.approx(0.3)
    traj = t.trajectory(0)
    assert traj is not None and traj.shape == (3, 1, 2) and t.trajectory(1) is None


def test_timeout_and_truncation() -> None:
    t = _tracker(2, window=100)
    pos = np.zeros((2, 1, 2))
    trunc = np.array([True, False])
    pos[:, 0, 0] = 0.1
    t.update(pos, np.zeros(2, bool), np.zeros(2, bool), trunc, np.ones(2), np.full(2, 5.0))
    assert t.outcome(0) == "timeout" and t.active.tolist() == [False, True]
    t.finish()
    assert t.outcome(1) == "timeout"


def test_slow_counter_resets_when_moving() -> None:
    t = _tracker(1, window=3)
    pos = np.zeros((1, 1, 2))
    for speed in (0.0, 0.0, 1.0, 0.0, 0.0):
        pos = pos + speed * 0.1
        t.update(pos, np.zeros(1, bool), np.zeros(1, bool), np.zeros(1, bool), np.ones(1), np.full(1, 5.0))
    assert t.active[0]  # never 3 slow steps in a row


@pytest.mark.parametrize("batch", [1, 3])
def test_slow_steady_approach_is_not_a_stall(batch: int) -> None:
    t = _tracker(batch, window=3)
    pos = np.zeros((batch, 1, 2))
    no = np.zeros(batch, dtype=bool)
    dist = 5.0
    step = np.array([0.0008, 0.0])
    for _ in range(12):  # speed 0.008 < 0.01, straight at the goal: closer by 0.0024 > 0.5 * 0.01 * 3 * 0.1
        pos = pos + step
        dist -= 0.0008
        t.update(pos, no, no, no, np.ones(batch), np.full(batch, dist))
    assert t.active.all()
    for _ in range(3):  # creeping sideways at the same speed: no progress, a stall
        pos = pos + step
        t.update(pos, no, no, no, np.ones(batch), np.full(batch, dist))
    assert [t.outcome(b) for b in range(batch)] == ["stalled"] * batch


@pytest.mark.parametrize("batch", [1, 2])
def test_oscillation_in_place_is_a_stall(batch: int) -> None:
    t = Tracker(
        np.zeros((batch, 1, 2)),
        dt=0.1,
        stall_speed=0.01,
        window=30,
        confine_side=0.2,
        confine_window=20,
        clearance=np.ones(batch),
        distance=np.full(batch, 3.0),
        record=np.zeros(batch, dtype=bool),
    )
    no = np.zeros(batch, dtype=bool)
    for k in range(1, 40):  # full speed back and forth between two points 0.1 apart
        pos = np.full((batch, 1, 2), 0.1 * (k % 2))
        t.update(pos, no, no, no, np.ones(batch), np.full(batch, 3.0))
        if not t.active.any():
            break
    assert [t.outcome(b) for b in range(batch)] == ["stalled"] * batch
    assert t.steps[0] == 20  # the first check (every 10 steps) with a full window


def test_turning_in_place_is_not_at_rest() -> None:
    """A unicycle turning in place (row 0, at omega = 1 rad per time unit) is not stalled however long the turn; one
    that neither moves nor turns (rows 1, 2) is, and so is a robot without a heading that stands still."""
    kw = {"dt": 0.1, "stall_speed": 0.01, "window": 3}
    three = {"clearance": np.ones(3), "distance": np.full(3, 5.0), "record": np.zeros(3, dtype=bool)}
    t = Tracker(np.zeros((3, 1, 2)), stall_turn=0.01, heading=np.zeros((3, 1)), **kw, **three)
    one = {"clearance": np.ones(1), "distance": np.full(1, 5.0), "record": np.zeros(1, dtype=bool)}
    plain = Tracker(np.zeros((1, 1, 2)), **kw, **one)
    no = np.zeros(3, dtype=bool)
    theta = np.zeros((3, 1))
    for _ in range(40):  # 4 time units: more than a half turn
        theta = theta.copy()
        theta[0] = np.angle(np.exp(1j * (theta[0] + 0.1)))  # wrapped at pi: still a turn of 0.1
        t.update(np.zeros((3, 1, 2)), no, no, no, np.ones(3), np.full(3, 5.0), None, theta)
        plain.update(np.zeros((1, 1, 2)), no[:1], no[:1], no[:1], np.ones(1), np.full(1, 5.0))
    assert [t.outcome(b) for b in range(3)] == ["running", "stalled", "stalled"]
    assert plain.outcome(0) == "stalled"
