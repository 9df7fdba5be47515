"""The formation ParallelEnv (PettingZoo): N disc robots reach a formation graph's shape (paper sec. VI)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from rantzer_envs.envs.formation.agents import agent_info, end_step
from rantzer_envs.envs.formation.config import FormationConfig
from rantzer_envs.envs.formation.layout import FormationObsLayout
from rantzer_envs.envs.formation.physics import (
    BRUTE_FORCE_MAX,
    all_pairs,
    candidate_pairs,
    pair_matrices,
    random_positions,
    sensed_slots,
    sensed_slots_dense,
    swept_step,
)
from rantzer_envs.world.pymunk_world import World

FloatArray = NDArray[np.float64]
ObsType = NDArray[np.float32]
ActionType = NDArray[np.float32]


class FormationEnv(ParallelEnv[str, ObsType, ActionType]):
    """Decentralized formation control with the robots of the paper's section VI.

    ## Description

    ``N`` disc robots of radius ``r_a`` (single integrators ``q_i' = u_i``) must reach the shape of a
    connected formation graph: ``q_i - q_j = c_ij`` on every edge (the set ``Phi``, up to translation),
    without touching each other. Robot ``i`` communicates with its graph neighbours ``N_i`` and senses the
    robots within ``sensing_range``, ``M_i``. The decentralized controller (8) of the paper is the baseline
    (:class:`rantzer_envs.policies.analytic_formation.AnalyticFormationPolicy`). Robot-robot contacts are
    resolved by swept tests of the simultaneous motion (no tunnelling at any ``dt`` or speed).

    ## Action Space

    Per agent ``Box(-1, 1, (2,), float32)``: a velocity in units of ``v_max``. Each component is clipped to
    ``[-1, 1]``, then the vector is norm-saturated to the unit disc; robot ``i`` moves by
    ``dt * v_max * a_i``. NaN/inf, mis-shaped or missing actions raise ``ValueError`` naming the agent.

    ## Observation Space

    Per agent a float32 ``Box`` of size ``3 (D + K)`` (``D`` = maximum degree, ``K = max_sensed``); lengths
    are divided by ``length_scale`` (the median ``|c_ij|``). Decode with ``env.layout.decode(obs)``.

    | Field               | Shape  | Meaning                                                    | Bounds    |
    |---------------------|--------|------------------------------------------------------------|-----------|
    | ``errors``          | (D, 2) | ``q_i - q_j - c_ij`` for ``j in N_i`` (0 if padded)        | unbounded |
    | ``neighbour_valid`` | (D,)   | 1 where the slot holds a neighbour                         | [0, 1]    |
    | ``sensed``          | (K, 2) | ``q_j - q_i`` of sensed robots, nearest first (0 if empty) | ``±s/L``  |
    | ``sensed_valid``    | (K,)   | 1 where the slot holds a sensed robot                      | [0, 1]    |

    ``K`` defaults to the most robots that fit within ``sensing_range`` without overlapping (capped at
    ``N - 1``); more sensed robots than ``K`` raise an error naming ``K``. ``state()`` is the global state
    ``[q / L (2N), desired / L (2N)]`` (positions, then the centred desired shape) for centralized critics.

    ## Rewards

    A weighted sum of named terms, reported in ``infos[agent]["reward_terms"]``. With ``reward="agent"``:
    ``formation`` = decrease of ``gamma_i / k_f`` in units of ``L^2`` (``gamma_i`` of eq. (7)),
    ``collision`` = ``-collision_penalty`` if robot ``i`` touched another robot, ``success`` =
    ``success_bonus`` on success. With ``reward="team"`` every agent gets the same reward, computed once per
    step: ``formation`` = decrease of ``a(q) / (k_f N L^2)``, ``collision`` = ``-collision_penalty`` if any
    robot touched another, ``success`` as above.

    ## Starting State

    The spec's ``start`` positions (``start="auto"`` or ``"spec"``) or, when the spec has none or
    ``start="random"``, uniform positions in the spec's arena (shrunk by ``r_a``) with every pair at least
    the repulsion zone ``sqrt(d + 4 r_a^2)`` apart, drawn from ``reset(seed=...)``. ``reset(options={"start":
    q})`` places the robots at ``q`` ``(N, 2)``.

    ## Episode End

    * Termination (all agents): success, every edge error ``|q_i - q_j - c_ij|`` is below
      ``success_tolerance * L`` (``infos[agent]["is_success"]``); or any robot-robot contact
      (``infos[agent]["collision"]``; ``infos[agent]["agent_collided"]`` marks the robots involved). On
      contact every robot stops just before the first touch.
    * Truncation (all agents): ``max_cycles`` steps.

    ## Arguments

    ``formation_v0.parallel_env(formation="paper-fig2", num_robots=None, formation_seed=0, reward="agent",
    max_cycles=None, dt=None, v_max=None, success_tolerance=0.02, collision_penalty=10.0,
    success_bonus=10.0, max_sensed=None, start="auto", render_mode=None)``: ``formation`` is a preset name
    (:data:`rantzer_envs.scenes.formations.FORMATION_PRESETS`), a formation file or a ``FormationSpec``;
    ``num_robots`` resizes ``line``, ``grid`` and ``random``; ``formation_seed`` seeds the ``random`` shape.
    ``v_max`` defaults to ``L`` per time unit; ``dt`` (``default_dt``) keeps a full-speed step below half the
    gap at which repulsion balances an attraction of ``4 v_max`` (so the controller (8) never touches), and
    ``max_cycles`` (``default_max_cycles``) is twice the steps needed to cross the arena at full speed; both
    live in :mod:`rantzer_envs.envs.formation.config`. For ``paper-fig2``: ``dt = 0.0024``, ``v_max = 0.02``,
    ``max_cycles = 6000``; for the generic presets ``v_max = 1``, ``dt ~ 0.01``.

    ## Version History

    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "formation_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 30,
        "is_parallelizable": True,
    }

    def __init__(self, **kwargs: Any) -> None:
        self.config = FormationConfig.from_kwargs(**kwargs)
        cfg = self.config
        spec = cfg.spec
        self.render_mode = cfg.render_mode
        n = spec.num_robots
        self.possible_agents = [f"robot_{k}" for k in range(n)]
        self.agents: list[str] = []
        self._live: frozenset[str] = frozenset()
        self.layout = FormationObsLayout(
            max_degree=int(spec.table.index.shape[1]),
            max_sensed=cfg.max_sensed,
            length_scale=cfg.length_scale,
            sensing_range=spec.sensing_range,
        )
        low, high = self.layout.bounds()
        self.observation_spaces = {a: spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents}
        self.action_spaces = {a: spaces.Box(-1.0, 1.0, (2,), dtype=np.float32) for a in self.possible_agents}
        self.state_space = spaces.Box(-np.inf, np.inf, (4 * n,), dtype=np.float32)
        self._brute = all_pairs(n) if n <= BRUTE_FORCE_MAX else None
        self._pair_diff = np.zeros((n, n, 2))
        self._slot_index = np.where(spec.table.valid, spec.table.index, np.arange(n)[:, None])
        self._step_length = cfg.v_max * cfg.dt
        self._reach = spec.sensing_range + 2.0 * self._step_length
        self._tol2 = (cfg.success_tolerance * cfg.length_scale) ** 2
        self._inv_area = 1.0 / cfg.length_scale**2
        self._desired_state = (spec.desired.ravel() / cfg.length_scale).astype(np.float32)
        self.q: FloatArray = np.zeros((n, 2))
        self.num_cycles = 0
        self._no_contact = np.zeros(n, dtype=bool)
        self._no_contact.setflags(write=False)
        self.collided = self._no_contact
        self._gamma = np.zeros(n)
        self._world: World | None = None
        self._renderer: Any = None
        self.np_random, self._np_random_seed = seeding.np_random(None)

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    @property
    def world(self) -> World:
        """The pymunk reference world with the robots at the current positions (built on first use)."""
        if self._world is None:
            spec = self.config.spec
            self._world = World(np.zeros((0, 2)), np.zeros(0), spec.robot_radius, spec.num_robots)
        self._world.set_positions(self.q)
        return self._world

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, ObsType], dict[str, dict[str, Any]]]:
        if seed is not None:
            self.np_random, self._np_random_seed = seeding.np_random(seed)
        self.q = self._initial_positions(options or {})
        self.agents = list(self.possible_agents)
        self._live = frozenset(self.agents)
        self.num_cycles = 0
        self.collided = self._no_contact
        pairs = candidate_pairs(self.q, self.config.spec.sensing_range, self._brute)
        obs, err2 = self._observe(pairs)
        self._gamma = 0.5 * np.sum(err2, axis=1)
        success = bool(err2.max(initial=0.0) < self._tol2)
        infos = {a: {"is_success": success, "collision": False, "agent_collided": False} for a in self.agents}
        if self.render_mode == "human":
            self.render()
        return dict(zip(self.agents, obs)), infos

    def _initial_positions(self, options: dict[str, Any]) -> FloatArray:
        spec = self.config.spec
        # Other option keys are ignored: PettingZoo's parallel_api_test passes arbitrary options.
        if "start" in options:
            q = np.array(options["start"], dtype=np.float64)
            if q.shape != (spec.num_robots, 2) or not np.all(np.isfinite(q)):
                raise ValueError(f"options['start']: must be finite positions of shape ({spec.num_robots}, 2)")
            close = candidate_pairs(q, 2 * spec.robot_radius, self._brute)
            if len(close):
                i, j = close[0]
                raise ValueError(f"options['start']: robots {i} and {j} overlap; positions must be collision free")
            return q
        if spec.start is not None and self.config.start != "random":
            return np.array(spec.start, dtype=np.float64)
        assert spec.arena is not None  # FormationConfig checks it
        zone = self.config.zone_radius
        return random_positions(self.np_random, spec.num_robots, spec.arena, zone, spec.robot_radius)

    def _observe(self, pairs: NDArray[np.int64]) -> tuple[ObsType, FloatArray]:
        """Observations ``(N, size)`` and squared edge errors per slot ``(N, D)`` at the current positions.

        ``pairs`` must hold every pair within sensing range (unused on the small-``N`` path, which caches
        the pair matrices for the next step's sweep).
        """
        spec = self.config.spec
        table = spec.table
        q = self.q
        # core.local_errors with padded slots pointing at the robot itself (0 error without a mask);
        # tests/envs/test_formation_env.py checks it against the core.
        err = q[:, None, :] - q[self._slot_index] - table.offset
        err2 = err[..., 0] * err[..., 0] + err[..., 1] * err[..., 1]
        if self._brute is not None:
            self._pair_diff, d2 = pair_matrices(q)
            rel, valid = sensed_slots_dense(self._pair_diff, d2, spec.sensing_range, self.config.max_sensed)
        else:
            rel, valid = sensed_slots(q, pairs, spec.sensing_range, self.config.max_sensed)
        return self.layout.encode(err, table.valid, rel, valid), err2

    def _actions_array(self, actions: dict[str, Any]) -> FloatArray:
        """Validated actions stacked in agent order, shape ``(N, 2)``."""
        agents = self.agents
        if actions.keys() != self._live:
            missing = [a for a in agents if a not in actions]
            extra = [a for a in actions if a not in self._live]
            raise ValueError(f"actions: missing agent(s) {missing[:5]}, unexpected agent(s) {extra[:5]}")
        try:
            arr = np.array([actions[a] for a in agents], dtype=np.float64)
        except (TypeError, ValueError):
            arr = np.zeros(0)
        if arr.shape != (len(agents), 2):
            for a in agents:
                shape = np.shape(actions[a])
                if shape != (2,):
                    raise ValueError(f"actions[{a!r}]: shape {shape}, must be (2,)")
            raise ValueError("actions: must be numeric arrays of shape (2,)")
        if not np.isfinite(arr).all():
            bad = agents[int(np.argmax(~np.isfinite(arr).all(axis=1)))]
            raise ValueError(f"actions[{bad!r}]={actions[bad]!r}: must be finite (no NaN or inf)")
        return arr

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, ObsType],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        cfg = self.config
        spec = cfg.spec
        a = self._actions_array(actions).clip(-1.0, 1.0)
        norm2 = np.einsum("ni,ni->n", a, a)
        if norm2.max() > 1.0:
            a /= np.sqrt(np.maximum(norm2, 1.0))[:, None]
        delta = a * self._step_length
        if self._brute is not None:
            # q_i - q_j = -diff[i, j] of the matrices cached at the current positions
            pairs, start = self._brute, -self._pair_diff[self._brute[:, 0], self._brute[:, 1]]
        else:
            pairs, start = candidate_pairs(self.q, self._reach), None
        self.q, _, hits = swept_step(self.q, delta, spec.robot_radius, pairs, start, self._step_length)
        self.num_cycles += 1
        obs, err2 = self._observe(pairs)
        gamma = 0.5 * err2.sum(axis=1)
        success = bool(err2.max(initial=0.0) < self._tol2)
        any_hit = len(hits) > 0
        if any_hit:
            collided = np.zeros(spec.num_robots, dtype=bool)
            collided[hits.ravel()] = True
            flags = collided.tolist()
            self.collided = collided
        else:
            flags = [False] * spec.num_robots
            self.collided = self._no_contact
        bonus = cfg.success_bonus if success else 0.0
        agents = self.agents
        if cfg.reward == "team":
            progress = float(self._gamma.sum() - gamma.sum()) * self._inv_area / spec.num_robots
            hit_term = -cfg.collision_penalty if any_hit else 0.0
            total = progress + hit_term + bonus
            rewards = dict.fromkeys(agents, total)
            infos = {
                ag: agent_info({"formation": progress, "collision": hit_term, "success": bonus}, success, any_hit, f)
                for ag, f in zip(agents, flags)
            }
        else:
            progress_i = ((self._gamma - gamma) * self._inv_area).tolist()
            penalty = -cfg.collision_penalty
            rewards = {}
            infos = {}
            for ag, p, f in zip(agents, progress_i, flags):
                c = penalty if f else 0.0
                rewards[ag] = p + c + bonus
                infos[ag] = agent_info({"formation": p, "collision": c, "success": bonus}, success, any_hit, f)
        self._gamma = gamma
        done = success or any_hit
        truncated = not done and self.num_cycles >= cfg.max_cycles
        observations, terminations, truncations = end_step(self, obs, done, truncated)
        return observations, rewards, terminations, truncations, infos

    def state(self) -> NDArray[np.float32]:
        """``[q / L, desired / L]`` flattened, shape ``(4N,)`` float32."""
        pos = (self.q.ravel() / self.config.length_scale).astype(np.float32)
        return np.concatenate([pos, self._desired_state])

    def edge_errors(self) -> FloatArray:
        """``|q_i - q_j - c_ij|`` per edge of the spec, shape ``(E,)`` (length units)."""
        spec = self.config.spec
        e = spec.edge_array
        return np.linalg.norm(self.q[e[:, 0]] - self.q[e[:, 1]] - spec.offset_array, axis=1)

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from rantzer_envs.envs.formation.render import FormationRenderer

            self._renderer = FormationRenderer(
                self.config, human=self.render_mode == "human", fps=int(self.metadata["render_fps"])
            )
        return self._renderer.draw(self.q, self.collided)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_world"] = None
        return state
