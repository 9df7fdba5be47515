"""Draws from each batch row's generator made ahead, many rows at a time, handed out in the same order.

A batched env resets a few rows per step, too few to pay for a numpy pass over them. :class:`RowStock` keeps,
per row, the results of the next :data:`DEPTH` draws from the row's own generator (a random scene, a random
start): a row that starts an episode takes its next stocked result (a row without one draws it then), and
once :data:`BATCH` rows are short of a full stock, one more result for each of them is drawn in one pass.
Each row's generator is consumed in the order the results are used, so a row sees exactly what it would see
drawing each result when needed. So the draws made in any stretch of steps match the results used in it
(within ``DEPTH`` per row), and :meth:`RowStock.give_back` rewinds the generators past the unused ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: Results stocked per row (a row that ends episodes quickly rarely runs out).
DEPTH = 2
#: Rows short of a full stock that trigger a pass drawing one more result for each of them (at most).
BATCH = 1024
#: Fewer rows than this that need a result now (and have none stocked) are drawn by the ``few`` function.
FEW = 16

#: ``draw(rngs) -> (fields, drawn)``: one result per generator, as arrays ``(n, *shape)`` per field, and the
#: uniforms ``(n,)`` each result took from its generator.
Drawer = Callable[[list[np.random.Generator]], tuple[tuple[FloatArray, ...], IntArray]]


def compiled_kernels() -> ModuleType | None:
    """:mod:`~rantzer_envs.envs.nav.fast_kernels`, or None when numba cannot be imported (the numpy path)."""
    try:
        from rantzer_envs.envs.nav import fast_kernels
    except ImportError:
        return None
    return fast_kernels


class PicklesFast:
    """Pickling for the holders of an optional ``fast`` (:mod:`~rantzer_envs.envs.nav.fast_kernels`, a module):
    pickled as a flag, imported again on unpickling (None where numba cannot be imported: the numpy path, the
    same results)."""

    fast: ModuleType | None

    def __getstate__(self) -> dict[str, object]:
        state = self.__dict__.copy()
        state["fast"] = self.fast is not None
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.fast = compiled_kernels() if state.get("fast") else None


class RowStock(PicklesFast):
    """The next results of each of ``num_rows`` rows' generators, up to :data:`DEPTH` (module docstring).

    Parameters
    ----------
    num_rows : int
    shapes : sequence of tuples
        The shape of each field of one result.
    draw : Drawer
        Draws one result per generator (the pass).
    few : callable, optional
        ``few(rngs) -> fields`` for a few rows without a stocked result (default: ``draw``).
    batch : int, optional
        Rows short of a full stock that trigger a pass (default :data:`BATCH`, at most a quarter of the rows,
        at least :data:`FEW`).
    fast : module, optional
        :mod:`~rantzer_envs.envs.nav.fast_kernels`: the stocked results are handed out in compiled code (the
        same results).
    """

    def __init__(
        self,
        num_rows: int,
        shapes: Sequence[tuple[int, ...]],
        draw: Drawer,
        few: Callable[[list[np.random.Generator]], tuple[FloatArray, ...]] | None = None,
        batch: int | None = None,
        fast: ModuleType | None = None,
    ) -> None:
        self.fast = fast
        self._draw_fn = draw
        self._few_fn = few
        # a quarter of the rows at most: rows that end episodes quickly must not wait for all the others
        self.batch = max(FEW, min(BATCH, num_rows // 4)) if batch is None else batch
        # a ring of DEPTH results per row: the next one at `head`, `count` of them stocked
        self._shapes = [tuple(shape) for shape in shapes]
        self._fields = [np.zeros((num_rows, DEPTH, *shape)) for shape in shapes]
        self._drawn = np.zeros((num_rows, DEPTH), dtype=np.int64)  # uniforms each stocked result took
        self._head = np.zeros(num_rows, dtype=np.int64)
        self._count = np.zeros(num_rows, dtype=np.int64)

    def take(self, rows: NDArray[np.intp], rng_of: Callable[[int], np.random.Generator]) -> tuple[FloatArray, ...]:
        """The results for ``rows`` (distinct, in order): the stocked ones, else drawn now."""
        missing = rows[self._count[rows] == 0]
        if FEW <= missing.size:
            self._draw(missing, rng_of)
        out, have = self._hand_out(rows)
        if not have.all():  # a few rows that used up their stock since the last pass
            now = np.flatnonzero(~have)
            rngs = [rng_of(i) for i in rows[now].tolist()]
            drawn = self._draw_fn(rngs)[0] if self._few_fn is None else self._few_fn(rngs)
            for whole, part in zip(out, drawn):
                whole[now] = part
        short = np.flatnonzero(self._count < DEPTH)
        if short.size >= self.batch:
            self._draw(short, rng_of)
        return out

    def _hand_out(self, rows: NDArray[np.intp]) -> tuple[tuple[FloatArray, ...], NDArray[np.bool_]]:
        """The next stocked result of each of ``rows`` (their rings advanced) and which rows had one (the others'
        entries are to be drawn); in compiled code with ``fast``
        (:func:`~rantzer_envs.envs.nav.fast_kernels.take_stocked`)."""
        if self.fast is not None:
            n = rows.shape[0]
            widths = [math.prod(shape) for shape in self._shapes]
            flat = tuple(f.reshape(f.shape[0], DEPTH, w) for f, w in zip(self._fields, widths))
            outs = tuple(np.empty((n, w)) for w in widths)
            have = np.empty(n, dtype=bool)
            self.fast.take_stocked(rows, self._count, self._head, DEPTH, flat, outs, have)
            return tuple(o.reshape(n, *shape) for o, shape in zip(outs, self._shapes)), have
        have = self._count[rows] > 0
        head = self._head[rows]
        out = tuple(f[rows, head] for f in self._fields)
        took = rows[have]
        self._head[took] = (head[have] + 1) % DEPTH
        self._count[took] -= 1
        return out, have

    def forget(self, rows: Sequence[int]) -> None:
        """Drop the stocked results of ``rows`` (their generators were replaced)."""
        self._count[list(rows)] = 0

    def give_back(self, rngs: Sequence[np.random.Generator | None]) -> None:
        """Rewind each generator to before its stocked results and drop them (the rows stop drawing these
        results; their generators then continue as if nothing had been drawn ahead)."""
        for i in np.flatnonzero(self._count).tolist():
            rng = rngs[i]
            assert rng is not None
            slots = (int(self._head[i]) + np.arange(int(self._count[i]))) % DEPTH
            bits = rng.bit_generator
            assert isinstance(bits, np.random.PCG64), "the rows' generators are gymnasium's (PCG64)"
            bits.advance(-int(self._drawn[i, slots].sum()))  # PCG64 steps back as well as forward
        self._count[:] = 0

    def _draw(self, rows: NDArray[np.intp], rng_of: Callable[[int], np.random.Generator]) -> None:
        """One more result for each of ``rows`` (each short of a full stock) into the stock."""
        fields, drawn = self._draw_fn([rng_of(i) for i in rows.tolist()])
        slot = (self._head[rows] + self._count[rows]) % DEPTH
        for whole, part in zip(self._fields, fields):
            whole[rows, slot] = part
        self._drawn[rows, slot] = drawn
        self._count[rows] += 1
