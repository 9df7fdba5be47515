"""The compiled step of the batched RantzerNav (``kernels="numba"``), and the choice of kernels.

:class:`CompiledStep` is the stepper :class:`~rantzer_envs.envs.nav.vector.RantzerNavVectorEnv` owns in table
mode when numba is chosen: it runs the step through the numba loops of :mod:`~rantzer_envs.envs.nav.fast_kernels`
instead of the numpy kernels of :class:`~rantzer_envs.envs.nav.vector_motion.NumpyStep`: the same rules in the
same order (saturate, sweep, back-off, auto-reset, stay put, sensing, reward), the same results, on per-row slot
tables (random scenes, small fixed scenes) and on the candidates of a shared index (a large fixed scene;
regathered in compiled code too). The lidar mode keeps the numpy step. The episode sampler has its own
compiled twin (:func:`~rantzer_envs.envs.nav.compiled.compiled_placer`, the same scenes), whatever the kernels.
numba is optional (``pip install rantzer_envs[fast]``); without it ``"auto"`` picks numpy."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav.compiled import compiled_kernels
from rantzer_envs.envs.nav.heading import unicycle_advance
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.envs.nav.pipeline import REWARD_TERMS
from rantzer_envs.envs.nav.vector_motion import NumpyStep, StepParts
from rantzer_envs.envs.nav.vector_rows import NavRows
from rantzer_envs.world.contact import _ARC_PIECE_TURN, _CANDIDATE_SLACK
from rantzer_envs.world.pymunk_world import CONTACT_SKIN
from rantzer_envs.world.sensing import sense_table_xy

#: The values of the batched env's ``kernels`` argument.
KERNELS = ("auto", "numba", "numpy")


def resolve_kernels(kernels: object, compiled: Callable[[], ModuleType | None] | None = None) -> str:
    """``"numba"`` or ``"numpy"`` for the ``kernels`` argument: ``"auto"`` is numba when ``compiled()`` (the
    compiled kernels' module, None when numba cannot be imported) gives one; by default the navigation step's
    (:func:`~rantzer_envs.envs.nav.compiled.compiled_kernels`, looked up at the call).

    Raises ``ValueError`` for any other value, and for ``"numba"`` without numba.
    """
    if not isinstance(kernels, str) or kernels not in KERNELS:
        raise ValueError(f"kernels={kernels!r}: must be one of {KERNELS}")
    if kernels == "numpy":
        return "numpy"
    if (compiled_kernels if compiled is None else compiled)() is None:
        if kernels == "numba":
            raise ValueError(
                "kernels='numba': numba is not installed (or cannot be imported); "
                "install it with `pip install rantzer_envs[fast]`, or pass kernels='auto' or 'numpy'"
            )
        return "numpy"
    return "numba"


class CompiledStep(NumpyStep):
    """The batched step on the compiled kernels (see the module docstring): :class:`NumpyStep`'s results.

    Parameters
    ----------
    rows, layout, max_episode_steps
        As :class:`~rantzer_envs.envs.nav.vector_motion.NumpyStep` (table observations only).
    fast : module
        :mod:`~rantzer_envs.envs.nav.fast_kernels`.
    """

    def __init__(
        self, rows: NavRows, layout: NavObservationLayout, max_episode_steps: int | None, fast: ModuleType
    ) -> None:
        super().__init__(rows, layout, max_episode_steps)
        self._fast = fast
        self._buffers: dict[int, NDArray[np.float64]] = {}
        self._no_heading = np.empty(0)  # a holonomic robot senses in the world frame

    def step(self, actions: Any) -> StepParts:
        """:meth:`NumpyStep.step` on the compiled kernels: the same results."""
        fast = self._fast
        r = self.rows
        n = r.num_envs
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (n, 2):
            raise ValueError(f"actions: must have shape ({n}, 2), got shape {a.shape}")
        q = r._q
        new = np.empty((n, 2))
        collided = np.empty(n, dtype=bool)
        bad = self._arc(a, new, collided) if r._kin is not None else self._sweep(a, new, collided)
        if bad:
            rows = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            raise ValueError(f"actions: rows {rows[:10].tolist()} are not finite (NaN or inf)")
        resetting = r._autoreset
        r._q = new
        r._steps += 1
        reset_rows = np.flatnonzero(resetting)
        if reset_rows.size:  # NEXT_STEP autoreset: these rows start a new episode instead (at a free start)
            r._reset_rows(reset_rows)
        slots = r._slots_of
        if slots is not None:
            slots.update(new, fast=fast)  # in place: the sweep above was the last reader of the old candidates
        # every value is written (a unicycle's rotated into its frame in float64, then rounded once)
        obs = np.empty((n, self.layout.size), dtype=np.float32)
        count = np.empty(n, dtype=np.int64)
        dist = np.empty(n)
        clear = np.empty(n)
        stayed = np.empty(n, dtype=bool)
        first_bad = self._sense_compiled(new, q, resetting, collided, obs, count, dist, clear, stayed, True)
        if slots is not None and stayed.any():  # the rows that stayed put: their candidates at the old position
            rows = np.flatnonzero(stayed)
            slots.update(new[rows], rows)
            first_bad = self._sense_compiled(new, q, resetting, collided, obs, count, dist, clear, stayed, False)
        r._count = count
        if first_bad >= 0:
            self._raise_too_many_active(int(first_bad))
        pdist = r._progress_distance(new, dist)
        terms = np.empty((len(REWARD_TERMS), n))
        reward = np.empty(n)
        success = np.empty(n, dtype=bool)
        terminated = np.empty(n, dtype=bool)
        truncated = np.empty(n, dtype=bool)
        w = self.config.reward_weights
        fast.reward_rows(
            dist,
            r._pdist,
            pdist,
            collided,
            resetting,
            r._steps,
            -1 if self.max_episode_steps is None else self.max_episode_steps,
            self.config.goal_tolerance,
            w.progress,
            w.time,
            w.goal,
            w.collision,
            terms,
            reward,
            success,
            terminated,
            truncated,
        )
        terms_of = dict(zip(REWARD_TERMS, terms))
        return StepParts(
            obs, reward, terminated, truncated, terms_of, success, collided, dist, pdist, clear, reset_rows
        )

    def _sweep_args(self) -> tuple[Any, ...]:
        """The contact arguments of ``sweep_rows`` and ``arc_rows``: the slot-major discs, the shrunk arena, the
        candidate filter (``1 + slack``, floor) and the back-off skin."""
        r = self.rows
        discs = r._discs
        return (
            discs.cx,
            discs.cy,
            discs.radius,
            r._inner_lo,
            r._inner_hi,
            1.0 + _CANDIDATE_SLACK,
            r._sweep_floor,
            CONTACT_SKIN,
        )

    def _sweep(self, a: NDArray[np.float64], new: NDArray[np.float64], collided: NDArray[np.bool_]) -> int:
        """The holonomic motion (:func:`~rantzer_envs.envs.nav.fast_kernels.sweep_rows`); returns the number of
        rows whose action is not finite (nothing is then written)."""
        r = self.rows
        return int(
            self._fast.sweep_rows(
                r._q,
                a,
                r._step_len,
                *self._sweep_args(),
                new,
                collided,
                self._scratch(0, 7),
            )
        )

    def _arc(self, a: NDArray[np.float64], new: NDArray[np.float64], collided: NDArray[np.bool_]) -> int:
        """The motion of a unicycle's (or diff drive's) rows along the exact arc (:func:`~rantzer_envs.envs.nav.
        fast_kernels.arc_rows`, the twin of ``NumpyStep.move_arc``); the rows' headings and commands move with
        it. Returns the number of rows whose action is not finite (nothing is then changed)."""
        r = self.rows
        kin = r._kin
        assert kin is not None
        discs = r._discs
        dt = self.config.dt
        theta = np.empty(r.num_envs)
        command = r._command.copy()
        out = self._fast.arc_rows(
            r._q,
            r._theta,
            a,
            command,
            kin.kind == "diff_drive",
            kin.v_max,
            kin.omega_max,
            kin.wheel_base,
            kin.forward_only,
            -1.0 if kin.accel_max is None else kin.accel_max,
            -1.0 if kin.alpha_max is None else kin.alpha_max,
            dt,
            *self._sweep_args(),
            _ARC_PIECE_TURN,
            new,
            theta,
            collided,
            self._scratch(0, 8),
            r._trig,
        )
        if out < 0:
            return -int(out)
        if out:  # rows turning by more than a piece in the step: swept in pieces on numpy, as NumpyStep does
            rows = np.flatnonzero(np.abs(command[:, 1]) * dt > _ARC_PIECE_TURN)
            state = np.concatenate([r._q[rows], r._theta[rows, None]], axis=1)
            cen = np.stack([discs.cx[:, rows].T, discs.cy[:, rows].T], axis=-1)
            lo, hi = r._inner_lo[rows], r._inner_hi[rows]
            trig = r._trig[:, rows]  # their headings' cosines and sines, looked up by arc_rows
            moved, hit = unicycle_advance(
                state, command[rows, 0], command[rows, 1], dt, cen, discs.radius[:, rows].T, lo, hi, trig
            )
            r._trig[:, rows] = trig
            new[rows] = moved[:, 0:2]
            theta[rows] = moved[:, 2]
            collided[rows] = hit
        r._command = command
        r._theta = theta
        return 0

    def _sense_compiled(
        self,
        q: NDArray[np.float64],
        before: NDArray[np.float64],
        resetting: NDArray[np.bool_],
        collided: NDArray[np.bool_],
        obs: NDArray[np.float32],
        count: NDArray[np.int64],
        dist: NDArray[np.float64],
        clear: NDArray[np.float64],
        stayed: NDArray[np.bool_],
        stay: bool,
    ) -> int:
        """:func:`~rantzer_envs.envs.nav.fast_kernels.sense_rows` on this env's discs and arenas."""
        r = self.rows
        discs = r._discs
        ob = r._ob
        return int(
            self._fast.sense_rows(
                q,
                before,
                resetting,
                collided,
                discs.cx,
                discs.cy,
                discs.radius,
                ob.lo,
                ob.hi,
                ob.rho,
                float(ob.rho[0]),
                r._goal,
                self.config.max_obstacles,
                r.sensing_range,
                float(r._d[0]),
                self.layout.walls,
                stay,
                obs,
                count,
                dist,
                clear,
                self._scratch(1, discs.cx.shape[0]),
                self._scratch(2, 3),
                stayed,
                self._no_heading if r._kin is None else r._theta,
                r._trig,
            )
        )

    def _scratch(self, which: int, rows: int) -> NDArray[np.float64]:
        """Scratch buffer ``which`` of the kernels, ``(rows, B + 8)`` float64 (kept between steps; the kernels
        use the first ``B`` columns). The padding puts the rows on different cache sets: rows ``B`` doubles
        apart, ``B`` a multiple of 512, would all share one set and evict each other."""
        bufs = self._buffers
        buf = bufs.get(which)
        if buf is None or buf.shape[0] != rows:
            buf = bufs[which] = np.empty((rows, self.rows.num_envs + 8))
        return buf

    def _raise_too_many_active(self, i: int) -> None:
        """Raise :func:`~rantzer_envs.world.sensing.too_many_active` for row ``i``, as the numpy sensing of
        that row does (:func:`~rantzer_envs.world.sensing.sense_table_xy` on its slots)."""
        r = self.rows
        discs = r._discs
        x, y = float(r._q[i, 0]), float(r._q[i, 1])
        slots = zip(discs.cx[:, i].tolist(), discs.cy[:, i].tolist(), discs.radius[:, i].tolist())
        sense_table_xy(x, y, slots, self.config.max_obstacles, r.sensing_range, float(r._d[0]))
        raise AssertionError(f"row {i}: the compiled sensing dropped an active zone that the numpy one keeps")

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_fast"] = None  # compiled code: found again on unpickling (the env keeps it or steps on numpy)
        state["_buffers"] = {}
        return state
