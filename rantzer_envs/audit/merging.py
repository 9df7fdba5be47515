"""Trajectory merging for basin estimates: a start that reaches the track of another shares its fate.

The navigation flow is deterministic and autonomous, so two starts whose paths meet end in the same
place. :class:`TrackCache` rasterises the segment of every step of every moving start into a fine grid
of cells (each cell remembers the first start that passed through it); a start whose step enters a
cell of another start's track stops there (``FlowOutcome.MERGED``) and later takes the outcome of the
start it joined (:meth:`TrackCache.roots`). Cells near given points (the scene's saddles, whose stable
manifolds separate the basins) never merge. :func:`ambiguous_joins` finds the merged starts that joined
next to the track of a start with another outcome; the basin estimate integrates those exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.audit.field import SceneField
from rantzer_envs.core.flow import FlowOutcome, FlowResult, eigh_2x2
from rantzer_envs.core.profile import FloatArray

#: Side of a merge cell, in length units: well below one flow step (``BASIN_DT`` at speed 1 travels 0.2).
MERGE_CELL = 0.05
#: Largest number of cells of the grid; a larger region gets coarser cells.
MAX_CELLS = 20_000_000
#: Radius around a separating saddle within which a track's passage unsettles the starts that joined it before.
SADDLE_RADIUS = 0.5
#: Patience (steps) of the second pass over stalled starts: a start that slowed down near a saddle
#: (close to its stable manifold) gets this long to leave on its own side before it counts as trapped.
RETRY_PATIENCE = 400
#: Rounds of redoing unsettled merged starts; after that every merged start still unsettled is redone.
MAX_ROUNDS = 4
_FREE, _BLOCKED = -1, -2


class TrackCache:
    """Cells visited by the starts of one batched flow, usable as ``absorb_fn`` of ``integrate_flow``.

    Parameters
    ----------
    lo, hi : array, shape (2,)
        Corners of the region covered by cells; outside it nothing merges.
    batch : int
        Number of starts of the flow (the ``rows`` passed in are indices into them).
    max_step : float
        Longest step of the flow (``max_speed * dt``); each step's segment is sampled at half a cell.
    cell : float
        Side of a cell.
    """

    def __init__(
        self,
        lo: ArrayLike,
        hi: ArrayLike,
        batch: int,
        *,
        max_step: float,
        cell: float | None = None,
        goal: ArrayLike | None = None,
        k_a: float = 0.0,
        dt: float = 1.0,
        slow: float | None = 0.3,
    ) -> None:
        self.goal = None if goal is None or slow is None else np.asarray(goal, dtype=np.float64)
        self._slow = (
            (slow or 0.0) * 2.0 * k_a * dt
        )  # a step shorter than slow x the attraction's alone: near a critical point
        self.cap = max_step
        cell = MERGE_CELL if cell is None else cell
        self.lo = np.asarray(lo, dtype=np.float64)
        span = np.maximum(np.asarray(hi, dtype=np.float64) - self.lo, cell)
        cell = max(cell, math.sqrt(float(span[0] * span[1]) / MAX_CELLS))
        self.cell = cell
        self.shape = (int(span[0] // cell) + 1, int(span[1] // cell) + 1)
        self.owner = np.full(self.shape[0] * self.shape[1], _FREE, dtype=np.int64)
        self.parent = np.arange(batch, dtype=np.int64)
        self.joined_cell = np.full(batch, -1, dtype=np.int64)
        self.visited = np.zeros(self.owner.size, dtype=np.int32)  # the step at which the owner passed
        self.joined_step = np.zeros(batch, dtype=np.int64)  # ... the cell a start joined
        self.step = 0
        count = max(1, math.ceil(max_step / (0.5 * cell)))
        self._t = np.arange(count + 1, dtype=np.float64) / count  # 0 (the start of the step) .. 1

    def last_near(self, points: FloatArray, radius: float) -> NDArray[np.int64]:
        """Per start, the last step at which its track passed a cell within ``radius`` of one of ``points``
        ``(K, 2)`` (-1: never)."""
        last = np.full(self.parent.size, -1, dtype=np.int64)
        reach = math.ceil(radius / self.cell)
        offsets = np.arange(-reach, reach + 1)
        for p in points:
            ci, cj = np.floor((p - self.lo) / self.cell).astype(np.int64)
            ii, jj = np.meshgrid(ci + offsets, cj + offsets, indexing="ij")
            centre = self.lo + (np.stack([ii, jj], axis=-1) + 0.5) * self.cell
            near = np.hypot(*(centre - p).transpose(2, 0, 1)) <= radius + 0.5 * self.cell
            near &= (ii >= 0) & (ii < self.shape[0]) & (jj >= 0) & (jj < self.shape[1])
            flat = ii[near] * self.shape[1] + jj[near]
            owned = self.owner[flat] >= 0
            np.maximum.at(last, self.owner[flat][owned], self.visited[flat][owned].astype(np.int64))
        return last

    def unsafe(self, last: NDArray[np.int64], settled: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Starts not ``settled`` (merged, not integrated exactly since) whose fate the join does not decide:
        the track they joined passed near a critical point (``last``: the last such step of each track) at
        or after the joining cell, or belongs to such a start. Near a saddle neighbouring paths part."""
        open_ = ~settled
        out = open_ & (last[self.parent] >= self.joined_step)
        while True:
            nxt = out | (open_ & out[self.parent])
            if np.array_equal(nxt, out):
                return out
            out = nxt

    def resolve(self, settled: NDArray[np.bool_]) -> NDArray[np.int64]:
        """For each start, the first ``settled`` start (its own or a redone outcome) along its chain of joins."""
        node = np.arange(self.parent.size)
        while True:
            nxt = np.where(settled[node], node, self.parent[node])
            if np.array_equal(nxt, node):
                return node
            node = nxt

    def cells(self, points: FloatArray) -> NDArray[np.int64]:
        """Flat cell index of each point ``(..., 2)``; -1 outside the grid."""
        ij = np.floor((points - self.lo) / self.cell).astype(np.int64)
        i, j = ij[..., 0], ij[..., 1]
        inside = (i >= 0) & (i < self.shape[0]) & (j >= 0) & (j < self.shape[1])
        return np.where(inside, i * self.shape[1] + j, -1)

    def roots(self) -> NDArray[np.int64]:
        """For each start, the start it finally joined (itself if it never merged)."""
        root = self.parent.copy()
        while True:
            nxt = self.parent[root]
            if np.array_equal(nxt, root):
                return root
            root = nxt

    def __call__(
        self, rows: NDArray[np.intp], old: FloatArray, new: FloatArray, hess: FloatArray | None = None
    ) -> NDArray[np.bool_]:
        pts = old[:, None, :] + self._t[None, :, None] * (new - old)[:, None, :]
        flat = self.cells(pts)
        own = np.where(flat >= 0, self.owner[np.maximum(flat, 0)], _BLOCKED)
        hit = (own >= 0) & (own != rows[:, None])
        self.step += 1
        joined = np.zeros(rows.size, dtype=bool)
        hits = np.flatnonzero(hit.any(axis=1))
        if hits.size:
            first = np.argmax(hit[hits], axis=1)
            target = own[hits, first]
            root = target.copy()
            while True:  # the start at the end of the target's chain
                nxt = self.parent[root]
                if np.array_equal(nxt, root):
                    break
                root = nxt
            # joining one's own follower is no join, nor joining a chain that ends at a start joining now
            ok = ~np.isin(root, rows[hits])
            hits, first, target = hits[ok], first[ok], target[ok]
            self.parent[rows[hits]] = target
            self.joined_cell[rows[hits]] = flat[hits, first]
            self.joined_step[rows[hits]] = self.visited[flat[hits, first]]
            joined[hits] = True
        claim = (own == _FREE) & ~joined[:, None]
        self.owner[flat[claim]] = np.broadcast_to(rows[:, None], flat.shape)[claim]
        self.visited[flat[claim]] = self.step
        return joined


def outcome_labels(outcome: NDArray[np.int64], finals: FloatArray, resolution: float = 0.25) -> NDArray[np.int64]:
    """A class per start: one for the goal, one for unfinished, one per place (to ``resolution``) of a stall."""
    key = np.zeros((outcome.size, 3), dtype=np.int64)
    key[:, 0] = outcome
    stalled = outcome == FlowOutcome.STALLED
    key[stalled, 1:] = np.round(finals[stalled] / resolution).astype(np.int64)
    _, label = np.unique(key, axis=0, return_inverse=True)
    return np.asarray(label, dtype=np.int64).reshape(-1)


def ambiguous_joins(
    cache: TrackCache, label: NDArray[np.int64], merged: NDArray[np.bool_], margin: int = 2
) -> NDArray[np.int64]:
    """Merged starts whose joining cell has, within ``margin`` cells, a cell on the track of a start of
    another class than theirs (``label`` after resolving; cells are labelled with their first visitor's)."""
    rows = np.flatnonzero(merged)
    if rows.size == 0:
        return rows
    owner = cache.owner
    cell_label = np.where(owner >= 0, label[np.maximum(owner, 0)], -1)
    nx, ny = cache.shape
    ci, cj = np.divmod(cache.joined_cell[rows], ny)
    bad = np.zeros(rows.size, dtype=bool)
    for di in range(-margin, margin + 1):
        for dj in range(-margin, margin + 1):
            i, j = ci + di, cj + dj
            inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            there = np.where(inside, cell_label[np.where(inside, i * ny + j, 0)], -1)
            bad |= (there >= 0) & (there != label[rows])
    return rows[bad]


def exact_outcomes(flow: Callable[..., FlowResult], starts: FloatArray) -> tuple[NDArray[np.int64], FloatArray]:
    """Outcomes and final states of ``starts``, each integrated on its own; stalled starts once more from where
    they stopped with ``retry_patience`` (the stall test also fires next to saddles)."""
    result = flow(starts)
    outcome, finals = result.outcome.copy(), result.final.copy()
    stalled = np.flatnonzero(outcome == FlowOutcome.STALLED)
    if stalled.size:
        again = flow(finals[stalled], patience=RETRY_PATIENCE)
        outcome[stalled], finals[stalled] = again.outcome, again.final
    return outcome, finals


def merged_outcomes(
    flow: Callable[..., FlowResult],
    field: SceneField,
    k_a: float,
    starts: FloatArray,
    region: tuple[FloatArray, FloatArray],
    *,
    dt: float,
    saddles: ArrayLike,
    critical: ArrayLike,
) -> tuple[NDArray[np.int64], FloatArray]:
    """:func:`exact_outcomes` of ``starts`` with trajectory merging (``flow(q0, absorb_fn=..., patience=...)``).

    The flow from either side of each of the ``saddles`` ``(K, 2)`` along its unstable eigenvector (0.02 away,
    or a quarter of the way to the nearest other of the ``critical`` points), integrated exactly, tells the
    saddles that separate basins (the two sides end differently). A merged start whose joined track
    passed within ``SADDLE_RADIUS`` of a separating saddle at or after the joining cell is integrated exactly
    from where it stopped, and so is one that joined within two cells of a track of another outcome; repeated
    until nothing changes (a redone start changes the outcomes next to its track), at most ``MAX_ROUNDS``
    times, then every merged start not yet redone is.
    """
    pts = np.asarray(saddles, dtype=np.float64).reshape(-1, 2)
    count = pts.shape[0]
    sides = np.zeros((0, 2))
    ok = np.ones(0, dtype=bool)
    if count:
        _w, v = eigh_2x2(field.hessian(pts, np.full(count, k_a)))
        others = np.asarray(critical, dtype=np.float64).reshape(-1, 2)
        gap = np.linalg.norm(pts[:, None, :] - others[None, :, :], axis=-1)
        gap = np.where(gap > 1e-9, gap, np.inf).min(axis=1, initial=np.inf)
        away = np.minimum(0.02, 0.25 * gap)[:, None] * v[:, :, 0]  # along the eigenvector of the negative eigenvalue
        sides = np.concatenate([pts + away, pts - away])
        ok = field.free(sides)
        sides[~ok] = np.concatenate([pts, pts])[~ok]
    separating = np.zeros((0, 2))
    if count:  # the two sides of each saddle, integrated exactly: which saddles separate basins
        outcome, finals = exact_outcomes(flow, sides)
        label = outcome_labels(outcome, finals)
        separating = pts[(label[:count] != label[count:]) | ~ok[:count] | ~ok[count:]]
    lo, hi = region
    cache = TrackCache(lo, hi, starts.shape[0], max_step=dt)
    result = flow(starts, absorb_fn=cache)
    outcome, finals = result.outcome.copy(), result.final.copy()
    stalled = np.flatnonzero(outcome == FlowOutcome.STALLED)
    if stalled.size:
        again = flow(finals[stalled], patience=RETRY_PATIENCE)
        outcome[stalled], finals[stalled] = again.outcome, again.final
    stops = finals.copy()
    merged = outcome == FlowOutcome.MERGED
    settled = ~merged
    last = cache.last_near(separating, SADDLE_RADIUS)
    for rounds in range(MAX_ROUNDS + 1):
        owner = cache.resolve(settled)
        out, fin = outcome[owner], finals[owner]
        redo = cache.unsafe(last, settled)
        redo[ambiguous_joins(cache, outcome_labels(out, fin), merged & ~settled)] = True
        if not redo.any():
            break
        if rounds == MAX_ROUNDS:  # still changing: every merged start on its own
            redo = merged & ~settled
        outcome[redo], finals[redo] = exact_outcomes(flow, stops[redo])
        settled |= redo
    owner = cache.resolve(settled)
    return outcome[owner], finals[owner]
