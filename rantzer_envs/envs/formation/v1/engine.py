"""The batched engine of ``formation_v1``: ``B`` copies of the formation in one state ``(B, N, 2)``, arrays in and out.

Row ``b`` plays the episodes drawn from its own generator (seeded ``seed + b`` by :meth:`FormationBatch.reset`),
so it equals a ``parallel_env`` reset with ``seed + b`` (the parallel env *is* this engine at ``B = 1``). Rows
that end are reset at the next step (``autoreset=True``: Gymnasium's ``AutoresetMode.NEXT_STEP``: that step
returns the new episode's first observation, reward 0 and no ending) or by the caller with
:meth:`FormationBatch.reset_rows` (``autoreset=False``). The step is the kernels of
:mod:`~rantzer_envs.envs.formation.v1.kernels` and the navigation world: swept contacts against discs and walls
(:mod:`~rantzer_envs.world.contact`), obstacle and wall sensing (:mod:`~rantzer_envs.world.sensing`,
:mod:`~rantzer_envs.world.walls`), lidar (:mod:`~rantzer_envs.world.lidar`); scenes of more than
:data:`~rantzer_envs.envs.nav.single.SCAN_LIMIT` obstacles are read through one spatial index per copy
(:class:`~rantzer_envs.scenes.spatial.ObstacleIndex`), so the cost of a step does not grow with ``M``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray

from rantzer_envs.core.kinematics import unicycle_motion_trig, wrap_angle
from rantzer_envs.envs.formation.v1 import kernels as K
from rantzer_envs.envs.formation.v1.config import FormationV1Config
from rantzer_envs.envs.formation.v1.episodes import Episode, EpisodeSampler
from rantzer_envs.envs.formation.v1.fast_step import FormationFastStep
from rantzer_envs.envs.formation.v1.layout import FormationV1Layout
from rantzer_envs.envs.nav.heading import heading_trig, rotate_pairs, unicycle_hold_geometry
from rantzer_envs.envs.nav.single import SCAN_LIMIT
from rantzer_envs.scenes.spatial import SENTINEL, ObstacleIndex
from rantzer_envs.world.contact import Discs, geometry, sweep_geometry
from rantzer_envs.world.lidar import lidar, ray_angles
from rantzer_envs.world.sensing import sense_geometry
from rantzer_envs.world.walls import wall_rows

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
KERNELS = ("auto", "numpy", "numba")
#: Names of the reward terms, in the order they are summed.
REWARD_TERMS = ("formation", "goal", "collision", "success")
_SLACK = 1e-9


class FormationBatch(FormationFastStep):
    """``B`` copies of ``formation_v1`` (module docstring); keyword arguments are ``parallel_env``'s.

    Parameters
    ----------
    num_envs : int
        ``B``.
    kernels : {"auto", "numpy", "numba"}
        The step kernels: ``"numba"`` the compiled twin (:mod:`~rantzer_envs.envs.formation.v1.fast_kernels`, the
        same results; holonomic robots, table observations of at most ``SCAN_LIMIT`` obstacles and 24 robots;
        a unicycle or a differential drive steps on numpy, as its arc motion and arc contact are the navigation
        env's numpy functions), ``"numpy"`` the reference, ``"auto"`` numba when it imports.
    autoreset : bool
        Reset rows that ended at the next step (True) or leave them to :meth:`reset_rows` (False).
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": "NextStep"}

    def __init__(self, num_envs: int = 1, kernels: str = "auto", autoreset: bool = True, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        self._init_kernels(kernels)  # FormationFastStep: "numba" where it imports ("auto"), else "numpy"
        if not isinstance(autoreset, bool):
            raise ValueError(f"autoreset={autoreset!r}: must be True or False")
        self.config = cfg = FormationV1Config.from_kwargs(**kwargs)
        self.autoreset = autoreset
        self.sampler = EpisodeSampler(cfg)
        spec = cfg.spec
        b, n = int(num_envs), spec.num_robots
        self.num_envs, self.num_agents = b, n
        self.num_rows = b * n
        self.possible_agents = [f"robot_{k}" for k in range(n)]
        scale = cfg.length_scale
        self.layout = FormationV1Layout(
            cfg.observation, cfg.max_degree, cfg.max_sensed, cfg.max_obstacles, cfg.num_rays, cfg.task == "goal", scale,
            goal_flag=cfg.goal_flag,
        )  # fmt: skip
        (x0, y0), (x1, y1) = cfg.arena
        span = math.hypot(x1 - x0, y1 - y0)
        low, high = self.layout.bounds(cfg.lidar_range, span)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        m = cfg.num_obstacles
        self.num_obstacles = m
        #: the robots' kinematics (None: holonomic); a unicycle's (or diff drive's) headings, last commands
        #: ``(v, omega)`` (for the acceleration limits) and the observation pairs it sees in its own frame
        self._kin = cfg.robot_kinematics
        self._limited = self._kin is not None and (self._kin.accel_max is not None or self._kin.alpha_max is not None)
        self.state_size = 4 * n + (2 if cfg.task == "goal" else 0) + 3 * m + (0 if self._kin is None else n)
        self.state_space = spaces.Box(-np.inf, np.inf, (self.state_size,), dtype=np.float32)
        # constants of the step
        r_a = spec.robot_radius
        self._r_a = r_a
        self._contact = 2.0 * r_a
        self._active = float(spec.repulsion.d + 4.0 * r_a * r_a)
        self._d = float(spec.repulsion.d)
        step = cfg.step_length
        lidar_on = cfg.observation == "lidar"
        self._pair_reach = max(spec.sensing_range, 2 * r_a + 2 * step, cfg.lidar_range + r_a if lidar_on else 0.0)
        self._pair_reach *= 1.0 + _SLACK
        self._index_reach = max(spec.sensing_range, step, cfg.lidar_range if lidar_on else 0.0) * (1.0 + _SLACK)
        self._angles = ray_angles(cfg.num_rays)
        self._floor = 1e-9 * (1.0 + max(abs(x0), abs(x1), abs(y0), abs(y1)))
        rows = self.num_rows
        self._lo = np.tile(np.array([x0, y0], dtype=np.float64), (rows, 1))
        self._hi = np.tile(np.array([x1, y1], dtype=np.float64), (rows, 1))
        self._inner_lo = self._lo + r_a
        self._inner_hi = self._hi - r_a
        self._has_arena = np.ones(rows, dtype=bool)
        self._tol2 = (cfg.success_tolerance * scale) ** 2
        self._inv_area = 1.0 / scale**2
        self._scale_vec = self._obs_scale()
        self._indexed = m > SCAN_LIMIT
        self._every = K.every_pair(b, n) if n <= K.BRUTE_FORCE_MAX else None
        # state of every row
        self._q = np.zeros((rows, 2))
        self._desired = np.zeros((b, n, 2))
        self._neighbours = np.repeat(np.arange(rows, dtype=np.int64)[:, None], cfg.max_degree, axis=1)
        self._offset = np.zeros((rows, cfg.max_degree, 2))
        self._nvalid = np.zeros((rows, cfg.max_degree), dtype=bool)
        self._goal = np.zeros((b, 2))
        self._slot = np.zeros((rows, 2))
        self._obstacles = np.zeros((b, m, 3))  # centres and radii (not inflated), for state() and rendering
        self._slots = Discs(*(np.zeros((0 if self._indexed else m, rows)) for _ in range(4)))
        self._raw = np.zeros((0 if self._indexed else m, rows))
        self._indices: list[ObstacleIndex | None] = [None] * b
        self._steps = np.zeros(b, dtype=np.int64)
        self._pending = np.zeros(b, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * b
        self._gamma = np.zeros(rows)
        self._goal_pot = np.zeros(rows)
        self._collided = np.zeros((b, n), dtype=bool)
        self._obs = np.zeros((b, n, self.layout.size), dtype=np.float32)
        self._theta = np.zeros(rows)
        # the headings' cosines and sines with the heading each holds them for (NaN: none): computed at an
        # episode's start, then carried by the arcs' angle-addition formulas (nav.heading.heading_trig)
        self._trig = np.full((3, rows), np.nan)
        self._command = np.zeros((rows, 2))
        self._frame = None if self._kin is None else self.layout.frame_pairs()
        self._world: tuple[Discs, Any] | None = None
        self._started = False

    # -- public surface ---------------------------------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every row: row ``b`` draws its episode from a generator seeded ``seed + b`` (``seed=None``: the
        rows' own generators, from fresh entropy at the first reset). ``options`` (``B = 1``): ``"start"``
        ``(N, 2)``, ``"goal"`` ``(2,)``, ``"heading"`` ``(N,)`` (a unicycle or a differential drive). Returns
        observations ``(B, N, D)`` and infos (``"heading"`` ``(B, N)`` for a robot with a heading)."""
        self._seed_rows(np.arange(self.num_envs), seed)
        self._load_rows(np.arange(self.num_envs), options)
        self._started = True
        obs, success = self._observe_all()
        infos = {
            "is_success": success,
            "collision": np.zeros((self.num_envs, self.num_agents), dtype=bool),
        }
        if self._kin is not None:
            infos["heading"] = self.headings
        return obs, infos

    def reset_rows(self, mask: NDArray[np.bool_], seed: int | None = None) -> NDArray[np.float32]:
        """Reset the rows where ``mask`` ``(B,)`` is True (with ``seed``: row ``b`` seeded ``seed + b``); returns
        the observations of every row ``(B, N, D)``."""
        m = np.asarray(mask, dtype=bool).reshape(-1)
        if m.shape != (self.num_envs,):
            raise ValueError(f"mask: shape {np.shape(mask)}, must be ({self.num_envs},)")
        rows = np.flatnonzero(m)
        if not self._started:
            raise RuntimeError("reset_rows() before reset(); call reset() first")
        if rows.size:
            self._seed_rows(rows, seed)
            self._load_rows(rows, None)
            self._pending[rows] = False
            self._observe_all()
        return self._obs

    def step(
        self, actions: NDArray[np.floating]
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], BoolArray, BoolArray, dict[str, Any]]:
        """One step of every row: ``actions`` ``(B, N, 2)``. Returns observations ``(B, N, D)``, rewards
        ``(B, N)``, terminated and truncated ``(B,)`` and infos (``"is_success"`` ``(B,)``, ``"collision"``
        ``(B, N)``, ``"reward_terms"`` ``{name: (B, N)}``; ``"reset"`` ``(B,)`` the rows auto-reset by this step;
        ``"heading"`` ``(B, N)`` for a robot with a heading)."""
        if not self._started:
            raise RuntimeError("step() before reset(); call reset() first")
        b, n = self.num_envs, self.num_agents
        a = self._check_actions(actions)
        cfg = self.config
        resetting = self._pending.copy() if self.autoreset else np.zeros(b, dtype=bool)
        new, collided = self._move(a, resetting)
        self._q = new
        self._steps += 1
        world = self._world
        if resetting.any():
            rows = np.flatnonzero(resetting)
            collided.reshape(b, n)[rows] = False
            self._load_rows(rows, None)
            world = None
        gamma_prev, goal_prev = self._gamma, self._goal_pot
        obs, success = self._observe_all(world)
        coll = collided.reshape(b, n)
        self._collided = coll
        terms = self._reward_terms(gamma_prev, goal_prev, coll, success, resetting)
        reward = terms["formation"] + terms["goal"] + terms["collision"] + terms["success"]
        terminated = success | (cfg.terminate_on_collision & coll.any(axis=1))
        terminated &= ~resetting
        truncated = (self._steps >= cfg.max_cycles) & ~terminated & ~resetting
        if self.autoreset:
            self._pending = terminated | truncated
        infos: dict[str, Any] = {
            "is_success": success & ~resetting,
            "collision": coll,
            "reward_terms": {k: v.astype(np.float32) for k, v in terms.items()},
            "reset": resetting,
        }
        if self._kin is not None:
            infos["heading"] = self.headings
        return obs, reward.astype(np.float32), terminated, truncated, infos

    def state(self) -> NDArray[np.float32]:
        """The global state of every row ``(B, S)``: ``[q / L (2N), c / L (2N), q* / L (2, task "goal"),
        obstacles (cx, cy, r) / L (3M), theta (N, a robot with a heading: rad, not divided by L)]``."""
        b, n = self.num_envs, self.num_agents
        parts = [self._q.reshape(b, 2 * n), self._desired.reshape(b, 2 * n)]
        if self.config.task == "goal":
            parts.append(self._goal)
        parts.append(self._obstacles.reshape(b, -1))
        out = np.concatenate(parts, axis=1) / self.config.length_scale
        if self._kin is not None:
            out = np.concatenate([out, self._theta.reshape(b, n)], axis=1)
        return out.astype(np.float32)

    @property
    def positions(self) -> FloatArray:
        """Robot positions ``(B, N, 2)`` (a copy)."""
        return self._q.reshape(self.num_envs, self.num_agents, 2).copy()

    @property
    def headings(self) -> FloatArray:
        """Robot headings ``theta`` (rad, in ``[-pi, pi)``) ``(B, N)`` (a copy; zeros for holonomic robots)."""
        return self._theta.reshape(self.num_envs, self.num_agents).copy()

    @property
    def goals(self) -> FloatArray:
        """``q*`` of every row ``(B, 2)`` (zeros for ``task="shape"``)."""
        return self._goal.copy()

    @property
    def desired(self) -> FloatArray:
        """The centred desired shape of every row ``(B, N, 2)``."""
        return self._desired.copy()

    @property
    def obstacles(self) -> FloatArray:
        """Obstacles of every row ``(B, M, 3)``: centre and radius (not inflated)."""
        return self._obstacles.copy()

    def edges_of(self, b: int) -> list[tuple[int, int]]:
        """The graph edges ``(i, j)``, ``i < j``, of row ``b``'s shape."""
        n = self.num_agents
        nb = self._neighbours[b * n : (b + 1) * n] - b * n
        valid = self._nvalid[b * n : (b + 1) * n]
        return sorted({(i, int(j)) for i in range(n) for j, v in zip(nb[i], valid[i]) if v and i < j})

    # -- internals ------------------------------------------------------------------------------------------------
    def _obs_scale(self) -> FloatArray:
        """Per-entry factor of the observations: ``1 / L`` for lengths, 1 for flags."""
        lay = self.layout
        vec = np.full(lay.size, 1.0 / self.config.length_scale)
        s = lay.slices
        vec[s["neighbour_valid"]] = 1.0
        if "goal_flag" in s:
            vec[s["goal_flag"]] = 1.0
        if lay.mode == "table":
            vec[s["robots"].start + 2 : s["robots"].stop : 3] = 1.0
            vec[s["obstacles"].start + 3 : s["obstacles"].stop : 4] = 1.0
            vec[s["walls"].start + 2 : s["walls"].stop : 3] = 1.0
        return vec

    def _check_actions(self, actions: NDArray[np.floating]) -> FloatArray:
        b, n = self.num_envs, self.num_agents
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"actions: must be a numeric array of shape ({b}, {n}, 2)") from None
        if a.shape != (b, n, 2):
            raise ValueError(f"actions: shape {a.shape}, must be ({b}, {n}, 2)")
        if not np.isfinite(a).all():
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(
                f"actions[{bad[0]}, {bad[1]}]={a[bad[0], bad[1]].tolist()}: must be finite (no NaN or inf)"
            )
        return a.reshape(b * n, 2)

    def _seed_rows(self, rows: NDArray[np.intp], seed: int | None) -> None:
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed={seed!r}: must be None or an integer >= 0")
            for r in rows.tolist():
                self._rngs[r] = seeding.np_random(int(seed) + r)[0]
        for r in rows.tolist():
            if self._rngs[r] is None:
                self._rngs[r] = seeding.np_random()[0]

    def _load_rows(self, rows: NDArray[np.intp], options: dict[str, Any] | None) -> None:
        """Draw and load the next episode of ``rows``."""
        rngs = [self._rngs[r] for r in rows.tolist()]
        episodes = self.sampler.draw(rngs, options)
        for r, ep in zip(rows.tolist(), episodes):
            self._load(r, ep)
        if self._kin is not None:
            self._load_headings(rows, rngs, options)
        elif options and "heading" in options:
            raise ValueError("options['heading']: only robots with a heading (kinematics='unicycle' or 'diff_drive')")
        self._steps[rows] = 0
        self._pending[rows] = False

    def _load_headings(self, rows: NDArray[np.intp], rngs: list[Any], options: dict[str, Any] | None) -> None:
        """The headings of the robots of ``rows``: uniform in ``[-pi, pi)`` from each row's generator, drawn
        after its episode (so the holonomic robots' episode of a seed is unchanged), or ``options["heading"]``
        ``(N,)``; the last commands are zero."""
        n = self.num_agents
        given = None
        if options and "heading" in options:
            given = np.asarray(options["heading"], dtype=np.float64)
            if given.shape != (n,) or not np.isfinite(given).all():
                raise ValueError(f"options['heading']: must be {n} finite angles (rad), got {options['heading']!r}")
        for r, rng in zip(rows.tolist(), rngs):
            sl = slice(r * n, (r + 1) * n)
            self._theta[sl] = rng.uniform(-np.pi, np.pi, n)
            if given is not None:
                self._theta[sl] = wrap_angle(given)
            self._command[sl] = 0.0

    def _load(self, r: int, ep: Episode) -> None:
        n = self.num_agents
        sl = slice(r * n, (r + 1) * n)
        self._q[sl] = ep.start
        self._desired[r] = ep.desired
        self._neighbours[sl] = ep.neighbours + r * n
        self._offset[sl] = ep.offset
        self._nvalid[sl] = ep.valid
        self._goal[r] = ep.goal
        self._slot[sl] = ep.goal + ep.desired
        m = self.num_obstacles
        self._obstacles[r, :, 0:2] = ep.centers
        self._obstacles[r, :, 2] = ep.radii
        inflated = ep.radii + self._r_a
        if self._indexed:
            self._indices[r] = ObstacleIndex(ep.centers, inflated, self._index_reach)
        elif m:
            cx, cy, rad, r2 = self._slots
            cx[:, sl] = ep.centers[:, 0:1]
            cy[:, sl] = ep.centers[:, 1:2]
            rad[:, sl] = inflated[:, None]
            r2[:, sl] = (inflated * inflated)[:, None]
            self._raw[:, sl] = ep.radii[:, None]

    def _world_at(self, q: FloatArray) -> tuple[Discs, Any]:
        """The candidate discs of every robot at ``q`` (slot-major ``(C, R)``) and their geometry there."""
        if not self._indexed:
            return self._slots, geometry(q, self._slots)
        n = self.num_agents
        parts = []
        for r, index in enumerate(self._indices):
            assert index is not None
            parts.append(index.gather_slots(q[r * n : (r + 1) * n]))
        width = max(p[0].shape[0] for p in parts)
        cx = np.full((width, self.num_rows), SENTINEL)
        cy = np.full((width, self.num_rows), SENTINEL)
        rad = np.zeros((width, self.num_rows))
        for r, (px, py, pr) in enumerate(parts):
            c = px.shape[0]
            cx[:c, r * n : (r + 1) * n] = px
            cy[:c, r * n : (r + 1) * n] = py
            rad[:c, r * n : (r + 1) * n] = pr
        discs = Discs(cx, cy, rad, rad * rad)
        return discs, geometry(q, discs)

    def _move(self, a: FloatArray, resetting: BoolArray) -> tuple[FloatArray, BoolArray]:
        """The motion of every robot for finite actions ``a`` ``(R, 2)`` (the rows of the ``resetting`` copies
        ``(B,)`` stay put): new positions ``(R, 2)`` and the robots held back ``(R,)``. Compiled where
        :meth:`~rantzer_envs.envs.formation.v1.fast_step.FormationFastStep._compiled_step_applies`."""
        if self._compiled_step_applies():
            return self._move_compiled(a, resetting)
        if self._kin is not None:
            return self._move_arcs(a, resetting)
        cfg = self.config
        b, n = self.num_envs, self.num_agents
        delta = K.displacement(a, cfg.step_length)
        if resetting.any():
            delta.reshape(b, n, 2)[resetting] = 0.0
        q = self._q
        discs, geo = self._discs, self._geo  # the world at q, from the last observation
        alpha = sweep_geometry(q, delta, geo, discs, self._inner_lo, self._inner_hi, self._floor)
        frac = K.static_fraction(alpha, delta)
        hit_static = alpha < 1.0
        pairs, sep = self._pairs, self._sep
        frac, hit_robot = K.hold_back(frac, delta, pairs, sep, self._contact)
        new = q + delta
        moved = frac < 1.0
        if moved.any():
            rows = np.flatnonzero(moved)
            new[rows] = q[rows] + frac[rows, None] * delta[rows]
        collided = hit_static | hit_robot
        new, stuck = self._settle(q, new, pairs)
        collided |= stuck
        return new, collided

    def _move_arcs(self, a: FloatArray, resetting: BoolArray) -> tuple[FloatArray, BoolArray]:
        """:meth:`_move` of unicycles (or differential drives): each robot holds its command ``(v, omega)``
        along the exact arc (:func:`~rantzer_envs.core.kinematics.unicycle_motion_trig`: the headings' cosines
        and sines carried from step to step).

        What is swept: (1) each robot's arc against its candidate discs and its walls, exactly
        (:func:`~rantzer_envs.envs.nav.heading.unicycle_hold_geometry`, the navigation env's arc contact),
        stopping :data:`~rantzer_envs.world.pymunk_world.CONTACT_SKIN` (arc length) before the first contact;
        (2) robot pairs: the holonomic rule :func:`~rantzer_envs.envs.formation.v1.kernels.hold_back` on the
        *chords* of those arcs (start to end point), each robot's fraction of its chord then taken as the same
        fraction of its time on the arc (a prefix of an arc swept clear in (1), so still clear of discs and
        walls); (3) the exact check of the end points (:meth:`_settle`: a robot that would overlap a disc, a
        wall or a robot stays where it was). Not swept: two robots' arcs against each other (an arc, and a
        point at a fraction of its time, lie within its sagitta ``(|v| / |omega|) (1 - cos(omega dt / 2))``,
        about ``|v omega| dt^2 / 8``, of its chord), so two robots may pass closer than ``2 r_a`` within a
        step by about that much; they never end a step overlapping, and no robot ever enters an obstacle or
        a wall. The heading turns with the time held (a robot sent back by the end-point check keeps its new
        heading, as the navigation env's robot)."""
        kin = self._kin
        assert kin is not None
        n = self.num_agents
        dt = float(self.config.dt)
        previous = (self._command[:, 0], self._command[:, 1]) if self._limited else None
        v, omega = kin.command(a, previous, dt)
        if resetting.any():
            rows = np.flatnonzero(np.repeat(resetting, n))
            v[rows] = 0.0
            omega[rows] = 0.0
        self._command[:, 0] = v
        self._command[:, 1] = omega
        q = self._q
        state = np.empty((q.shape[0], 3))
        state[:, 0:2] = q
        state[:, 2] = self._theta
        trig = self._trig
        c, s = heading_trig(self._theta, trig)
        held, hit_static = unicycle_hold_geometry(
            state, v, omega, dt, self._geo, self._discs, self._inner_lo, self._inner_hi, self._floor, (c, s)
        )
        end, nc, ns = unicycle_motion_trig(state, c, s, v, omega, held)
        pairs = self._pairs
        frac, hit_robot = K.hold_back(np.ones(q.shape[0]), end[:, 0:2] - q, pairs, self._sep, self._contact)
        moved = np.flatnonzero(frac < 1.0)
        if moved.size:
            end[moved], nc[moved], ns[moved] = unicycle_motion_trig(
                state[moved], c[moved], s[moved], v[moved], omega[moved], frac[moved] * held[moved]
            )
        self._theta = wrap_angle(end[:, 2])
        trig[0], trig[1], trig[2] = self._theta, nc, ns
        new, stuck = self._settle(q, np.ascontiguousarray(end[:, 0:2]), pairs)
        return new, hit_static | hit_robot | stuck

    def _settle(self, q: FloatArray, new: FloatArray, pairs: NDArray[np.int64]) -> tuple[FloatArray, BoolArray]:
        """Exact check of the final positions: robots that would overlap a disc, a wall or a robot stay at ``q``
        (again, until none does). Returns the positions and those robots."""
        stuck = np.zeros(q.shape[0], dtype=bool)
        while True:
            discs, geo = self._world_at(new)
            bad = K.overlapping(new, geo, self._lo, self._hi, self._r_a, pairs, self._contact) & ~stuck
            if not bad.any():
                self._world = (discs, geo)
                return new, stuck
            new[bad] = q[bad]
            stuck |= bad

    def _observe_all(self, world: tuple[Discs, Any] | None = None) -> tuple[NDArray[np.float32], BoolArray]:
        """Sense every robot at the current positions (``world``: the candidate discs and geometry there, if
        known); caches the observations, ``gamma`` and the goal potential; returns observations ``(B, N, D)``
        and the success of each row ``(B,)``."""
        if self._compiled_step_applies():
            compiled = self._observe_compiled()
            if compiled is not None:
                if "goal_flag" in self.layout.slices:
                    compiled[0][..., self.layout.slices["goal_flag"]] = float(self.config.task == "goal")
                return compiled
            world = None  # the numpy path raises the error (or writes the rows) from the world at q
        cfg = self.config
        spec = cfg.spec
        q = self._q
        rows = self.num_rows
        b, n = self.num_envs, self.num_agents
        self._discs, self._geo = self._world_at(q) if world is None else world
        self._pairs, self._sep = K.robot_pairs(q, b, n, self._pair_reach, self._every)
        buf = np.zeros((rows, self.layout.size))
        v = self.layout.views(buf)
        err = K.formation_errors(q, self._neighbours, self._offset)
        v["errors"][:] = err
        v["neighbour_valid"][:] = self._nvalid
        err2 = np.einsum("rki,rki->rk", err, err)
        self._gamma = 0.5 * err2.sum(axis=1)
        to_goal = self._slot - q
        g2 = np.einsum("ri,ri->r", to_goal, to_goal)
        self._goal_pot = 0.5 * g2 if cfg.task == "goal" else np.zeros(rows)
        if self.layout.mode == "table":
            K.sense_robots(self._pairs, self._sep, rows, cfg.max_sensed, spec.sensing_range, self._active, v["robots"])
            geo = self._geo
            sense_geometry(
                q, geo.ox, geo.oy, geo.d2, geo.surface, self._discs.radius, cfg.max_obstacles, spec.sensing_range,
                self._d, True, v["obstacles"],
            )  # fmt: skip
            wall_rows(q, self._lo, self._hi, spec.sensing_range, float(self._r_a), v["walls"])
        else:
            v["lidar"][:] = self._lidar(q)
        if cfg.task == "goal":
            v["goal"][:] = to_goal
        if "goal_flag" in v:
            v["goal_flag"][:] = float(cfg.task == "goal")
        if self._frame is not None:  # a robot with a heading senses the offsets in its own frame
            rotate_pairs(buf, self._frame, self._theta, heading_trig(self._theta, self._trig))
        buf *= self._scale_vec
        self._obs = buf.astype(np.float32).reshape(b, n, -1)
        success = err2.reshape(b, -1).max(axis=1, initial=0.0) < self._tol2
        if cfg.task == "goal":
            success &= g2.reshape(b, n).max(axis=1) < self._tol2
        return self._obs, success

    def _lidar(self, q: FloatArray) -> FloatArray:
        """Lidar ranges ``(R, rays)``: the obstacles (own radii), the other robots and the walls."""
        discs = self._discs
        raw = np.where(discs.radius > 0.0, discs.radius - self._r_a, 0.0)
        mask_o = discs.radius.T > 0.0
        rx, ry, mask_r = K.robot_discs(q, self._pairs, self._sep, self.num_rows, self.config.lidar_range + self._r_a)
        cx = np.concatenate([discs.cx.T, rx], axis=1)
        cy = np.concatenate([discs.cy.T, ry], axis=1)
        radius = np.concatenate([raw.T, np.full(rx.shape, self._r_a)], axis=1)
        mask = np.concatenate([mask_o, mask_r], axis=1)
        return lidar(
            q, cx, cy, radius, mask, self._lo, self._hi, self._has_arena, self._angles, self.config.lidar_range
        )

    def _reward_terms(
        self,
        gamma_prev: FloatArray,
        goal_prev: FloatArray,
        collided: BoolArray,
        success: BoolArray,
        resetting: BoolArray,
    ) -> dict[str, FloatArray]:
        """The named reward terms ``(B, N)`` (module docstring of the parallel env, "Rewards")."""
        cfg = self.config
        b, n = self.num_envs, self.num_agents
        formation = ((gamma_prev - self._gamma) * self._inv_area).reshape(b, n)
        goal = ((goal_prev - self._goal_pot) * self._inv_area).reshape(b, n)
        bonus = np.where(success, cfg.success_bonus, 0.0)[:, None] * np.ones((1, n))
        if cfg.reward == "team":
            formation = np.repeat(formation.mean(axis=1, keepdims=True), n, axis=1)
            goal = np.repeat(goal.mean(axis=1, keepdims=True), n, axis=1)
            hit = np.repeat(collided.any(axis=1, keepdims=True), n, axis=1)
        else:
            hit = collided
        collision = 0.0 - cfg.collision_penalty * hit
        terms = {"formation": formation, "goal": goal, "collision": collision, "success": bonus}
        if resetting.any():
            for v in terms.values():
                v[resetting] = 0.0
        return terms
